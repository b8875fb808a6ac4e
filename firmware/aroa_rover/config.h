// AROA rover firmware: every tuning constant in one place (SPEC 1, 3, 5; PROTOCOL.md).
#ifndef AROA_CONFIG_H
#define AROA_CONFIG_H

#include <stdint.h>

#define AROA_PROTOCOL_VERSION 1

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
#define SPEED_REFRESH_MS 200         // the speed command is repeated this often
#define ENCODER_PERIOD_MS 40
#define ROBOCLAW_REPLY_TIMEOUT_MS 10
#define ROBOCLAW_MISSES_FOR_FAULT 3
#define GYRO_PERIOD_MS 40            // heading integration step during a turn (thesis)
#define GYRO_CAL_PERIOD_MS 10
#define GYRO_CAL_SAMPLES 100
#define GYRO_RETRY_MS 1000
#define GYRO_SETTLE_MS 300           // heading integration runs on this long after a turn stops
#define IR_PERIOD_MS 10              // one ranger per step, round robin

// Motion (SPEC 5)
#define FORWARD_SPEED 3000L          // counts/s, about 0.1 m/s
#define TURN_SPEED 2500L
#define HEADING_TOLERANCE_DEG 1.1f
#define COUNTS_PER_METRE 27700.0f
#define ENCODER_GLITCH_COUNTS 15000L
#define ENCODER_REBASE_READS 5       // an encoder stuck invalid this many reads is re-based

// RoboClaw velocity PID (thesis), sent once the RoboClaw answers
#define PID_KP 0x00010000UL
#define PID_KI 0x00008000UL
#define PID_KD 0x00004000UL
#define PID_QPPS 44000UL

// Gyro L3GD20 (+-250 dps)
#define GYRO_DPS_PER_DIGIT 0.00875f
#define GYRO_SCALE 1.01f
#define KALMAN_PROCESS_NOISE 0.05f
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
enum : uint8_t { CMD_STOP = 1, CMD_FORWARD = 2, CMD_TURN_RIGHT = 3, CMD_TURN_LEFT = 4, CMD_STOPPED_BY_USER = 5 };

#endif
