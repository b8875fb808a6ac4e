// The rover's main loop as a non-blocking state machine: host link, watchdog, IR stops, gyro
// turns, RoboClaw transactions, odometry and telemetry. Each poll() does a little of each and
// returns; nothing here waits for hardware except one bounded SoftwareSerial packet write.
#ifndef AROA_ROVER_H
#define AROA_ROVER_H
#include <stdint.h>
#include "config.h"
#include "gyro_filter.h"
#include "hal.h"
#include "ir_rangers.h"
#include "link_codec.h"
#include "odometry.h"
#include "roboclaw.h"

enum : uint8_t {
  ACK_TAKEN = 0, ACK_UNKNOWN_COMMAND = 1, ACK_NO_HANDSHAKE = 2, ACK_BAD_PARAMETER = 3, ACK_REFUSED_FAULT = 4,
  ACK_STALE = 5, ACK_SUPERSEDED = 6,
};

enum : uint16_t {
  F_GYRO_MISSING = 1u << 0, F_ROBOCLAW_NO_ACK = 1u << 1, F_WATCHDOG_STOP = 1u << 2,
  F_ENCODER1_INVALID = 1u << 3, F_ENCODER2_INVALID = 1u << 4, F_POSE_INVALID = 1u << 5,
  F_IR_FAULT = 1u << 6, F_FRONT_OBSTACLE = 1u << 7, F_CLIFF = 1u << 8, F_NO_HOST = 1u << 9,
  F_HOST_SILENT = 1u << 10, F_CALIBRATING = 1u << 11,
};

#define ACK_QUEUE 4

float wrap_deg(float a);

class Rover {
 public:
  enum Mode : uint8_t { STOPPED, FORWARD, BACKWARD, CALIBRATING, TURNING, USER_STOPPED };

  explicit Rover(Hardware& hw);
  void begin(uint16_t boot_id, uint8_t reset_cause);
  void poll();

  // State, for the telemetry and the tests
  Mode mode() const { return mode_; }
  uint8_t state_code() const;
  uint16_t flags() const;
  int32_t speed_right() const { return m1_; }
  int32_t speed_left() const { return m2_; }
  float heading_deg() const { return heading_deg_; }
  const GyroBias& gyro_bias() const { return bias_; }
  uint16_t battery_dv() const { return battery_dv_; }  // tenths of a volt; 0: the last read failed
  uint16_t last_command_id() const { return last_cmd_; }
  uint8_t rx_bad() const { return rx_bad_; }
  uint8_t rx_gaps() const { return rx_gaps_; }
  const Odometry& odometry() const { return odo_; }
  const IrRangers& ir() const { return ir_; }
  void telemetry_body(uint8_t* body) const;

 private:
  void on_frame(const Frame& f, uint32_t now);
  void on_command(const uint8_t* body, uint32_t now);
  void learn_host_lag(uint32_t host_ms, uint32_t now, bool afresh);
  uint8_t take_command(uint8_t command, float parameter);
  uint8_t drive(Mode m, float mps, float default_mps);
  void on_encoders(uint8_t valid, int32_t d1, int32_t d2);
  void stop(Mode m);
  void set_speeds(int32_t m1, int32_t m2) { m1_ = m1; m2_ = m2; }
  void service_watchdog(uint32_t now);
  void service_ir(uint32_t now);
  void service_gyro(uint32_t now);
  void service_roboclaw(uint32_t now);
  void service_output(uint32_t now);
  void send(uint8_t type, const uint8_t* body, uint8_t n);
  void queue_ack(uint16_t id, uint8_t result);
  void drop_oldest_ack();

  Hardware& hw_;
  FrameReader reader_;
  RoboClawLink claw_;
  Odometry odo_;
  IrRangers ir_;
  GyroBias bias_;
  float last_rate_dps_;  // the last gyro reading, bias-corrected (0 while still)

  Mode mode_;
  uint8_t turn_cmd_;
  float target_deg_, heading_deg_;
  float enc_heading_deg_;  // the encoders' heading in this straight run (NAN: not anchored yet)
  bool enc_moved_;         // the last encoder read saw a wheel move
  int32_t m1_, m2_, sent_m1_, sent_m2_;
  bool speeds_sent_;
  bool setup_pending_, claw_was_faulty_;
  uint8_t enc_phase_, setup_step_;  // setup: 0 serial timeout, 1 PID M1, 2 PID M2
  bool enc1_ok_;
  uint32_t enc1_;
  uint16_t battery_dv_;

  bool gyro_ok_, no_host_, host_silent_, watchdog_stop_;
  uint16_t boot_id_, tx_seq_, last_cmd_, rx_seq_;
  uint16_t rx_cmd_;        // the newest command id received in this session (0: none)
  uint8_t rx_cmd_result_;  // and its result, for a duplicate
  int32_t host_lag_ms_;    // least (rover ms - host ms) seen this session: the host clock learnt
  bool have_rx_seq_;
  uint8_t reset_cause_, rx_bad_, rx_gaps_, ir_next_;
  uint32_t boot_ms_, last_host_ms_, next_telemetry_ms_, last_speed_ms_, last_enc_ms_;
  uint32_t last_gyro_ms_, last_gyro_try_ms_, last_ir_ms_, last_motion_ms_, last_leak_ms_, last_battery_ms_;

  bool hello_ack_pending_;
  uint8_t acks_;
  uint16_t ack_id_[ACK_QUEUE];
  uint8_t ack_result_[ACK_QUEUE];
};

#endif
