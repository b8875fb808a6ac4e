// The firmware's gyro bias filter as a filter, for the check against the simulator's model
// (tests/firmware/test_gyro_bias_model.py): each input line "still z" (still 1 or 0, z the raw
// reading in digits) is one gyro reading; each output line is "n mean" after it, as the rover's
// service_gyro() feeds the filter (add when still, moved otherwise).
#include <stdio.h>
#include "gyro_filter.h"

int main() {
  GyroBias b;
  b.reset();
  int still, z;
  while (scanf("%d %d", &still, &z) == 2) {
    if (still) b.add((float)z);
    else b.moved();
    printf("%d %.9g\n", b.n, (double)b.mean);
  }
  return 0;
}
