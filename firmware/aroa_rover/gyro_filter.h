// Gyro heading (SPEC 5, PROTOCOL.md "Heading"): the z-rate bias learnt from still readings.
#ifndef AROA_GYRO_FILTER_H
#define AROA_GYRO_FILTER_H
#include <stdint.h>
#include "config.h"

// A running mean of the still readings (digits) whose weight grows with the time stood still:
// each still reading counts 1 / n, n the still readings so far, up to GYRO_BIAS_WINDOW (then an
// exponential mean over that many). A motion may have moved the bias (warmth, drift), so the
// next rest starts with the old mean counting as GYRO_BIAS_PRIOR readings only: a short rest
// moves it a little, a long one replaces it with that rest's own mean.
// drivers/sim/gyro_bias.py is the same filter for the simulator (tests/firmware check they agree).
struct GyroBias {
  uint8_t n;
  float mean;
  void reset() { n = 0; mean = 0.0f; }
  void add(float z) {
    if (n < GYRO_BIAS_WINDOW) n++;
    mean += (z - mean) / (float)n;
  }
  void moved() {
    if (n > GYRO_BIAS_PRIOR) n = GYRO_BIAS_PRIOR;
  }
  // GYRO_BIAS_PRIOR >= GYRO_BIAS_MIN_SAMPLES: once known, a motion never makes it unknown again.
  bool known() const { return n >= GYRO_BIAS_MIN_SAMPLES; }
};

#endif
