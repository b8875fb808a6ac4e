// Gyro heading (SPEC 5, PROTOCOL.md "Heading"): the z-rate bias learnt from still readings.
#ifndef AROA_GYRO_FILTER_H
#define AROA_GYRO_FILTER_H
#include <stdint.h>
#include "config.h"

// Mean of the still readings (digits): the plain mean of the first GYRO_BIAS_WINDOW readings, then
// an exponential mean with weight 1 / GYRO_BIAS_WINDOW (it follows a slow temperature drift).
struct GyroBias {
  uint8_t n;
  float mean;
  void reset() { n = 0; mean = 0.0f; }
  void add(float z) {
    if (n < GYRO_BIAS_WINDOW) n++;
    mean += (z - mean) / (float)n;
  }
  bool known() const { return n >= GYRO_BIAS_MIN_SAMPLES; }
};

#endif
