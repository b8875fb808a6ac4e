// The four Sharp GP2D12 rangers (SPEC 1): two ahead for obstacles nearer than the camera's
// 0.5 m minimum, two looking down for cliffs.
#ifndef AROA_IR_RANGERS_H
#define AROA_IR_RANGERS_H
#include <stdint.h>
#include "config.h"

// ADC (10 bit, 5 V reference) to mm; 0 when outside the GP2D12's 0.10 - 0.80 m.
uint16_t gp2d12_mm(uint16_t adc);

class IrRangers {
 public:
  IrRangers();
  // One reading of ranger i (0, 1 front; 2, 3 down).
  void sample(uint8_t i, uint16_t adc);
  uint16_t mm(uint8_t i) const { return mm_[i]; }
  bool fault() const { return fault_mask_ != 0; }
  bool front_obstacle() const { return near_[0] >= IR_CONFIRM || near_[1] >= IR_CONFIRM; }
  bool cliff() const { return near_[2] >= IR_CONFIRM || near_[3] >= IR_CONFIRM; }

 private:
  uint16_t mm_[IR_COUNT];
  uint8_t near_[IR_COUNT];  // consecutive readings past the stop threshold
  uint8_t fault_mask_;
};

#endif
