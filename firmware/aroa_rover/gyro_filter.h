// Gyro heading for turns (SPEC 5): bias and variance from still samples, then the thesis's
// one-state Kalman filter on the z rate (in digits), integrated to degrees.
#ifndef AROA_GYRO_FILTER_H
#define AROA_GYRO_FILTER_H
#include <stdint.h>

// Welford's running mean and variance of the still samples.
struct GyroCalibration {
  uint8_t n;
  float mean, m2;
  void reset() { n = 0; mean = m2 = 0.0f; }
  void add(float z);
  float variance() const { return n > 1 ? m2 / (float)(n - 1) : 0.0f; }
};

class GyroHeading {
 public:
  // Start a turn's integration with the calibration's bias and variance (R).
  void start(float bias, float variance);
  // One raw z reading taken dt_s after the previous: the heading change so far, degrees
  // (clockwise positive with GYRO_SIGN as mounted).
  float update(int16_t raw_z, float dt_s);
  float angle_deg() const { return angle_deg_; }

 private:
  float bias_, r_, p_, x_, angle_deg_;
  bool first_;
};

#endif
