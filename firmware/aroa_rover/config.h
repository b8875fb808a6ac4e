// AROA rover firmware: every tuning constant in one place (SPEC 1, 3, 5; PROTOCOL.md).
#ifndef AROA_CONFIG_H
#define AROA_CONFIG_H

#include <stdint.h>

#define AROA_PROTOCOL_VERSION 3

// Links
#define HOST_BAUD 57600UL            // see PROTOCOL.md: safe beside the SoftwareSerial RoboClaw
#define ROBOCLAW_BAUD 38400UL
#define ROBOCLAW_RX_PIN 12           // the thesis's wiring: RoboClaw S2 -> D12, S1 <- D13
#define ROBOCLAW_TX_PIN 13
#define ROBOCLAW_ADDRESS 0x80
// The RoboClaw stops its motors after this long (100 ms units) without a packet: the last line of
// defence if this AVR hangs or resets. Speeds are refreshed every SPEED_REFRESH_MS, well within.
#define ROBOCLAW_SERIAL_TIMEOUT_DS 5

// Timing, ms
#define TELEMETRY_PERIOD_MS 40       // 25 Hz
#define WATCHDOG_MS 500              // no valid host frame for this long: stop
// A command the host issued longer ago than this (its issued_ms against the host clock as this
// rover has learnt it, PROTOCOL.md) is refused STALE instead of run late.
#define COMMAND_MAX_AGE_MS 300
// The learnt host clock offset is let go by 1 ms this often, so a rover clock that runs faster
// than the host's (up to 1/HOST_LAG_LEAK_MS = 244 ppm) never makes fresh commands look old.
#define HOST_LAG_LEAK_MS 4096
#define SPEED_REFRESH_MS 200         // the speed command is repeated this often
#define ENCODER_PERIOD_MS 40
#define ROBOCLAW_REPLY_TIMEOUT_MS 10
#define ROBOCLAW_MISSES_FOR_FAULT 3
#define BATTERY_PERIOD_MS 500        // the main battery's voltage is read this often (2 Hz)
#define GYRO_PERIOD_MS 40            // one gyro reading, always (the thesis's turn step)
#define GYRO_BIAS_MIN_SAMPLES 25     // 1 s of still readings: the bias is known, turns need no pause
#define GYRO_BIAS_WINDOW 250         // a rest's mean spans at most 10 s of still readings
#define GYRO_BIAS_PRIOR 25           // after a motion the old bias counts as 1 s of still readings
#define GYRO_RETRY_MS 1000
#define GYRO_SETTLE_MS 300           // the motors were told to stop this long ago: readings may be still
#define IR_PERIOD_MS 10              // one ranger per step, round robin

// Motion (SPEC 5). FORWARD and BACKWARD take their speed in m/s (0: the default).
#define DEFAULT_FORWARD_MPS 0.10f    // the thesis's speed
#define DEFAULT_BACKWARD_MPS 0.05f   // Nav2's BackUp
#define MAX_LINEAR_MPS 0.30f         // more is refused BAD_PARAMETER
#define TURN_SPEED 2500L
#define HEADING_TOLERANCE_DEG 1.1f
#define COUNTS_PER_METRE 27700.0f
#define FORWARD_SPEED 2770L          // counts/s of DEFAULT_FORWARD_MPS
// Heading from the encoders while driving straight: clockwise yaw = (left - right) / track. Mixed
// into the gyro heading with this weight per encoder read (a complementary filter, about 0.8 s).
#define ENCODER_TRACK_M 0.29f        // effective track of the skid-steer platform
#define ENCODER_YAW_WEIGHT 0.05f
#define ENCODER_GLITCH_COUNTS 15000L
#define ENCODER_REBASE_READS 5       // an encoder stuck invalid this many reads is re-based

// RoboClaw velocity PID (thesis), sent once the RoboClaw answers
#define PID_KP 0x00010000UL
#define PID_KI 0x00008000UL
#define PID_KD 0x00004000UL
#define PID_QPPS 44000UL

// Gyro L3GD20 (+-250 dps)
#define GYRO_DPS_PER_DIGIT 0.00875f
#include "gyro_scale.h"  // GYRO_SCALE: `aroa calibrate gyro --out gyro_scale.h` measures it
// +1: the integrated z rate is clockwise positive, as mounted on the thesis's rover (its turn
// code adds the integral to a clockwise heading). -1 if the board is mounted the other way up.
#define GYRO_SIGN 1

// GP2D12 rangers: A0 front-right, A1 front-left, A2 down-right, A3 down-left
#define IR_COUNT 4
#define IR_FRONT_STOP_MM 200         // nearer than this ahead: FORWARD stops
#define GP2D12_FIT_K 48000UL         // fit of the datasheet curve: mm = K / (adc - OFFSET)
#define GP2D12_FIT_OFFSET 20
// The reading rises as the object nears, also below the fit's 10 cm: ahead is blocked at or
// above the ADC of IR_FRONT_STOP_MM (260).
#define IR_FRONT_STOP_ADC (GP2D12_FIT_K / IR_FRONT_STOP_MM + GP2D12_FIT_OFFSET)
#define IR_CLIFF_MM 200              // a down ranger farther than this: no floor, FORWARD stops
#define IR_ADC_MIN 30                // below: output lower than a GP2D12 can give (unplugged)
#define IR_ADC_MAX 700               // above: higher than it can give (shorted)
#define IR_CONFIRM 2                 // consecutive readings before a stop

// Commands and states (SPEC 3)
enum : uint8_t {
  CMD_STOP = 1, CMD_FORWARD = 2, CMD_TURN_RIGHT = 3, CMD_TURN_LEFT = 4, CMD_STOPPED_BY_USER = 5, CMD_BACKWARD = 6,
};

#endif
