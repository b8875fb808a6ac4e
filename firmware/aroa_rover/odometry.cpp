#include "odometry.h"
#include <math.h>
#include "config.h"

bool EncoderTrack::step(bool read_ok, uint32_t value, int32_t& delta) {
  if (!read_ok) {
    valid = false;
    if (bad < 255) bad++;
    return false;
  }
  if (!have) {  // first reading: a reference, no distance yet
    prev = value;
    have = true;
    valid = true;
    bad = 0;
    delta = 0;
    return true;
  }
  int32_t d = (int32_t)(value - prev);  // wraps correctly across 2^32
  if (d > ENCODER_GLITCH_COUNTS || d < -ENCODER_GLITCH_COUNTS) {
    valid = false;
    if (bad < 255) bad++;
    // A sensible reading that keeps disagreeing is a new reference (e.g. the RoboClaw restarted
    // and reset its counters); the distance meanwhile came from the other encoder.
    if (bad >= ENCODER_REBASE_READS) {
      prev = value;
      bad = 0;
    }
    return false;
  }
  prev = value;
  valid = true;
  bad = 0;
  delta = d;
  return true;
}

void Odometry::reset() {
  x = y = 0.0f;
  e1 = EncoderTrack{0, false, false, 0};
  e2 = EncoderTrack{0, false, false, 0};
}

uint8_t Odometry::update(bool ok1, uint32_t enc1, bool ok2, uint32_t enc2, float heading_rad, bool turning,
                         int32_t& d1, int32_t& d2) {
  d1 = d2 = 0;
  bool v1 = e1.step(ok1, enc1, d1);
  bool v2 = e2.step(ok2, enc2, d2);
  // An encoder that missed this step is carried along by the other, so that its next good
  // reading only counts what happened after it (in a spin the sides move opposite ways).
  if (v1 && !v2 && e2.have) e2.prev += (uint32_t)(turning ? -d1 : d1);
  if (v2 && !v1 && e1.have) e1.prev += (uint32_t)(turning ? -d2 : d2);
  uint8_t valid = (uint8_t)(v1 | (v2 << 1));
  float counts;
  if (v1 && v2) counts = 0.5f * ((float)d1 + (float)d2);
  else if (turning) return valid;  // one side of a spin is not a translation
  else if (v1) counts = (float)d1;
  else if (v2) counts = (float)d2;
  else return valid;  // both invalid: the pose stays the last good one, reported invalid
  float d = counts / COUNTS_PER_METRE;
  x += d * sinf(heading_rad);
  y += d * cosf(heading_rad);
  return valid;
}
