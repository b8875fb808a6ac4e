// The gyro's scale: the firmware multiplies the gyro's rate by it (rover.cpp).
// The thesis's value; `aroa calibrate gyro MISSION --out firmware/aroa_rover/gyro_scale.h` measures
// the rover's own. Rebuild and upload the firmware (make -C firmware/aroa_rover upload) for it to count.
#define GYRO_SCALE 1.01f
