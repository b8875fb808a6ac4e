#include "ir_rangers.h"

uint16_t gp2d12_mm(uint16_t adc) {
  // Fit of the datasheet curve (config.h); valid 10 - 80 cm.
  if (adc <= 80 || adc > 560) return 0;
  uint32_t mm = GP2D12_FIT_K / (uint32_t)(adc - GP2D12_FIT_OFFSET);
  if (mm < 100 || mm > 800) return 0;
  return (uint16_t)mm;
}

IrRangers::IrRangers() : fault_mask_(0) {
  for (uint8_t i = 0; i < IR_COUNT; i++) {
    mm_[i] = 0;
    near_[i] = IR_CONFIRM;  // nothing known yet: treated as blocked until read
  }
}

void IrRangers::sample(uint8_t i, uint16_t adc) {
  bool broken = adc < IR_ADC_MIN || adc > IR_ADC_MAX;
  if (broken) fault_mask_ |= (uint8_t)(1u << i);
  else fault_mask_ &= (uint8_t)~(1u << i);
  uint16_t d = broken ? 0 : gp2d12_mm(adc);
  mm_[i] = d;
  bool stop;
  if (i < 2) {
    // Ahead: on the raw reading, so something nearer than the fit's 10 cm (mm 0) still stops.
    stop = broken || adc >= IR_FRONT_STOP_ADC;
  } else {
    // Down: the floor must be seen within the threshold; no reading or too far is a cliff.
    stop = broken || d == 0 || d > IR_CLIFF_MM;
  }
  if (stop) {
    if (near_[i] < 255) near_[i]++;
  } else {
    near_[i] = 0;
  }
}
