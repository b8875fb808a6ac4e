// Position from the two encoders (SPEC 5) with the thesis's glitch filter, integrated from
// increments so that no counts are lost between a read and an encoder reset.
#ifndef AROA_ODOMETRY_H
#define AROA_ODOMETRY_H
#include <stdint.h>

struct EncoderTrack {
  uint32_t prev;
  bool have;     // prev holds a good reading
  bool valid;    // the last reading was usable
  uint8_t bad;   // consecutive unusable readings
  // The counts moved since the last good reading, or false (read failed or jumped too far).
  bool step(bool read_ok, uint32_t value, int32_t& delta);
};

class Odometry {
 public:
  Odometry() { reset(); }
  void reset();
  // One pair of encoder reads. `turning`: the rover spins in place, so one encoder alone says
  // nothing about translation. heading_rad: mission frame, clockwise from +y. Returns which
  // encoders moved by a usable step (bit 0: M1, bit 1: M2), their counts in d1, d2.
  uint8_t update(bool ok1, uint32_t enc1, bool ok2, uint32_t enc2, float heading_rad, bool turning,
                 int32_t& d1, int32_t& d2);
  float x, y;  // m
  bool pose_valid() const { return e1.valid || e2.valid; }
  EncoderTrack e1, e2;
};

#endif
