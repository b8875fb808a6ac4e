#include "gyro_filter.h"
#include "config.h"

void GyroCalibration::add(float z) {
  n++;
  float delta = z - mean;
  mean += delta / (float)n;
  m2 += delta * (z - mean);
}

void GyroHeading::start(float bias, float variance) {
  bias_ = bias;
  r_ = variance;
  p_ = 1.0f;
  x_ = 0.0f;
  angle_deg_ = 0.0f;
  first_ = true;
}

float GyroHeading::update(int16_t raw_z, float dt_s) {
  float z = (float)raw_z - bias_;
  // Prediction (A = 1): the first step starts from the measurement itself, as the thesis did.
  float x_pri = first_ ? z : x_;
  float p_pri = p_ + KALMAN_PROCESS_NOISE;
  float k = p_pri / (p_pri + r_);
  x_ = x_pri + k * (GYRO_SCALE * z - x_pri);
  p_ = (1.0f - k) * p_pri;
  first_ = false;
  angle_deg_ += (float)GYRO_SIGN * x_ * GYRO_DPS_PER_DIGIT * dt_s;
  return angle_deg_;
}
