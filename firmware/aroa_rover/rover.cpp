#include "rover.h"
#include <math.h>
#include "bytes.h"

static const float kDegToRad = 0.0174532925f;

float wrap_deg(float a) {
  a = fmodf(a, 360.0f);
  if (a <= -180.0f) a += 360.0f;
  else if (a > 180.0f) a -= 360.0f;
  return a;
}

Rover::Rover(Hardware& hw) : hw_(hw), claw_(hw) {}

void Rover::begin(uint16_t boot_id, uint8_t reset_cause) {
  uint32_t now = hw_.now_ms();
  boot_id_ = boot_id;
  reset_cause_ = reset_cause;
  mode_ = STOPPED;
  turn_cmd_ = CMD_TURN_RIGHT;
  target_deg_ = heading_deg_ = 0.0f;
  enc_heading_deg_ = NAN;
  enc_moved_ = false;
  m1_ = m2_ = sent_m1_ = sent_m2_ = 0;
  speeds_sent_ = false;
  setup_pending_ = true;
  setup_step_ = 0;
  claw_was_faulty_ = false;
  enc_phase_ = 0;
  enc1_ok_ = false;
  enc1_ = 0;
  battery_dv_ = 0;
  no_host_ = true;
  host_silent_ = watchdog_stop_ = false;
  tx_seq_ = last_cmd_ = rx_seq_ = rx_cmd_ = 0;
  rx_cmd_result_ = ACK_TAKEN;
  host_lag_ms_ = 0;
  have_rx_seq_ = false;
  rx_bad_ = rx_gaps_ = ir_next_ = 0;
  boot_ms_ = last_host_ms_ = last_speed_ms_ = last_enc_ms_ = now;
  last_gyro_ms_ = last_ir_ms_ = last_motion_ms_ = last_leak_ms_ = now;
  last_battery_ms_ = now - BATTERY_PERIOD_MS;  // read once the RoboClaw is set up
  next_telemetry_ms_ = now;
  hello_ack_pending_ = false;
  acks_ = 0;
  odo_.reset();
  bias_.reset();
  last_rate_dps_ = 0.0f;
  uint8_t delimiter = 0;
  hw_.host_write(&delimiter, 1);  // ends any partial frame in the host's receiver
  gyro_ok_ = hw_.gyro_init();  // bounded by the I2C timeout; a missing gyro is a fault, not a hang
  last_gyro_try_ms_ = now;
}

uint8_t Rover::state_code() const {
  switch (mode_) {
    case FORWARD: return CMD_FORWARD;
    case BACKWARD: return CMD_BACKWARD;
    case CALIBRATING:
    case TURNING: return turn_cmd_;
    case USER_STOPPED: return CMD_STOPPED_BY_USER;
    default: return CMD_STOP;
  }
}

uint16_t Rover::flags() const {
  uint16_t f = 0;
  if (!gyro_ok_) f |= F_GYRO_MISSING;
  if (claw_.faulty()) f |= F_ROBOCLAW_NO_ACK;
  if (watchdog_stop_) f |= F_WATCHDOG_STOP;
  if (!odo_.e1.valid) f |= F_ENCODER1_INVALID;
  if (!odo_.e2.valid) f |= F_ENCODER2_INVALID;
  if (!odo_.pose_valid()) f |= F_POSE_INVALID;
  if (ir_.fault()) f |= F_IR_FAULT;
  if (ir_.front_obstacle()) f |= F_FRONT_OBSTACLE;
  if (ir_.cliff()) f |= F_CLIFF;
  if (no_host_) f |= F_NO_HOST;
  if (host_silent_) f |= F_HOST_SILENT;
  if (mode_ == CALIBRATING) f |= F_CALIBRATING;
  return f;
}

void Rover::stop(Mode m) {
  mode_ = m;
  set_speeds(0, 0);
}

void Rover::poll() {
  uint32_t now = hw_.now_ms();
  Frame f;
  for (uint8_t i = 0; i < 64; i++) {  // bounded: the loop must come round to the motors
    int16_t b = hw_.host_read();
    if (b < 0) break;
    FrameReader::Result r = reader_.feed((uint8_t)b, f);
    if (r == FrameReader::FRAME) on_frame(f, now);
    else if (r == FrameReader::REJECTED) rx_bad_++;
  }
  if (m1_ || m2_) last_motion_ms_ = now;  // still readings start GYRO_SETTLE_MS after this
  service_watchdog(now);
  service_ir(now);
  service_gyro(now);
  service_roboclaw(now);
  service_output(now);
}

// --- host link -------------------------------------------------------------------------------

void Rover::on_frame(const Frame& f, uint32_t now) {
  static const uint8_t body_len[] = {0, HELLO_BODY, COMMAND_BODY, HEARTBEAT_BODY};  // by host type
  if (f.type < MSG_HELLO || f.type > MSG_HEARTBEAT || f.body_len != body_len[f.type]) {
    rx_bad_++;  // a rover's frame (an echo) or a layout of another build
    return;
  }
  if (f.type == MSG_HELLO) have_rx_seq_ = false;  // a new host session counts afresh
  if (have_rx_seq_) {
    uint16_t gap = (uint16_t)(f.seq - rx_seq_ - 1);
    if (gap != 0 && gap <= 1000) rx_gaps_ += (uint8_t)gap;  // more is a host restart (PROTOCOL.md)
  }
  rx_seq_ = f.seq;
  have_rx_seq_ = true;
  last_host_ms_ = now;
  host_silent_ = false;

  if (f.type == MSG_HELLO) {
    // Either way a new session starts from rest; a host of another version is no host at all.
    no_host_ = f.body[0] != AROA_PROTOCOL_VERSION;
    last_cmd_ = rx_cmd_ = 0;
    learn_host_lag(get_u32(f.body + 1), now, true);
    if (mode_ != STOPPED) stop(STOPPED);
    hello_ack_pending_ = true;
  } else if (f.type == MSG_HEARTBEAT) {
    learn_host_lag(get_u32(f.body), now, false);
  } else {
    on_command(f.body, now);
  }
}

void Rover::learn_host_lag(uint32_t host_ms, uint32_t now, bool afresh) {
  int32_t lag = (int32_t)(now - host_ms);
  if (afresh || lag < host_lag_ms_) host_lag_ms_ = lag;
}

void Rover::on_command(const uint8_t* body, uint32_t now) {
  uint16_t id = get_u16(body);
  uint8_t command = body[2];
  uint8_t result;
  bool stop_cmd = command == CMD_STOP || command == CMD_STOPPED_BY_USER;
  uint16_t ahead = (uint16_t)(id - rx_cmd_);
  if (no_host_) {
    result = ACK_NO_HANDSHAKE;
  } else if (rx_cmd_ != 0 && ahead == 0) {
    queue_ack(id, rx_cmd_result_);  // a resend whose ACK was lost: answered, not run again
    return;
  } else if (rx_cmd_ != 0 && ahead >= 0x8000 && !stop_cmd) {
    result = ACK_SUPERSEDED;  // older than one already received: the host wants the newer one
  } else {
    uint32_t issued = get_u32(body + 7);
    learn_host_lag(issued, now, false);
    int32_t age = (int32_t)(now - issued) - host_lag_ms_;
    // Stopping late is still stopping: STOP is never refused.
    result = age > COMMAND_MAX_AGE_MS && !stop_cmd ? (uint8_t)ACK_STALE : take_command(command, get_f32(body + 3));
    if (rx_cmd_ == 0 || ahead < 0x8000) {
      rx_cmd_ = id;
      rx_cmd_result_ = result;
    }
  }
  if (result == ACK_TAKEN) {
    last_cmd_ = id;
    watchdog_stop_ = false;
  }
  queue_ack(id, result);
}

uint8_t Rover::drive(Mode m, float mps, float default_mps) {
  // NaN fails every comparison: refused with the infinities and the negatives.
  if (!(mps >= 0.0f && mps <= MAX_LINEAR_MPS)) return ACK_BAD_PARAMETER;
  // The front rangers look ahead and down in front: they refuse FORWARD only. Backing away
  // from a front obstacle or a step is what the host may want (PROTOCOL.md, BACKWARD).
  if (m == FORWARD && (ir_.front_obstacle() || ir_.cliff())) return ACK_REFUSED_FAULT;
  int32_t counts = lroundf((mps == 0.0f ? default_mps : mps) * COUNTS_PER_METRE);
  if (m == BACKWARD) counts = -counts;
  if (mode_ != m) enc_heading_deg_ = NAN;  // a new straight run: the encoders anchor afresh
  mode_ = m;
  set_speeds(counts, counts);
  return ACK_TAKEN;
}

uint8_t Rover::take_command(uint8_t command, float parameter) {
  switch (command) {
    case CMD_STOP: stop(STOPPED); return ACK_TAKEN;
    case CMD_STOPPED_BY_USER: stop(USER_STOPPED); return ACK_TAKEN;
    case CMD_FORWARD: return drive(FORWARD, parameter, DEFAULT_FORWARD_MPS);
    case CMD_BACKWARD: return drive(BACKWARD, parameter, DEFAULT_BACKWARD_MPS);
    case CMD_TURN_RIGHT:
    case CMD_TURN_LEFT:
      if (!(parameter == parameter) || parameter > 1e6f || parameter < -1e6f) return ACK_BAD_PARAMETER;
      if (!gyro_ok_) return ACK_REFUSED_FAULT;
      target_deg_ = wrap_deg(parameter);
      turn_cmd_ = command;
      if (mode_ == CALIBRATING || mode_ == TURNING) return ACK_TAKEN;  // a new target: keep going
      if (fabsf(wrap_deg(target_deg_ - heading_deg_)) <= HEADING_TOLERANCE_DEG) {
        stop(STOPPED);  // already there: the turn is done
        return ACK_TAKEN;
      }
      // The gyro is integrated all the time: a turn waits only while no bias is known yet.
      stop(bias_.known() ? TURNING : CALIBRATING);
      return ACK_TAKEN;
    default: return ACK_UNKNOWN_COMMAND;
  }
}

void Rover::drop_oldest_ack() {
  for (uint8_t i = 1; i < acks_; i++) {
    ack_id_[i - 1] = ack_id_[i];
    ack_result_[i - 1] = ack_result_[i];
  }
  acks_--;
}

void Rover::queue_ack(uint16_t id, uint8_t result) {
  if (acks_ == ACK_QUEUE) drop_oldest_ack();  // the host sent faster than the line drains
  ack_id_[acks_] = id;
  ack_result_[acks_] = result;
  acks_++;
}

void Rover::service_watchdog(uint32_t now) {
  if ((uint32_t)(now - last_leak_ms_) >= HOST_LAG_LEAK_MS) {
    last_leak_ms_ += HOST_LAG_LEAK_MS;
    host_lag_ms_++;
  }
  if ((uint32_t)(now - last_host_ms_) <= WATCHDOG_MS) return;
  host_silent_ = true;
  if (mode_ != STOPPED && mode_ != USER_STOPPED) {
    stop(STOPPED);
    watchdog_stop_ = true;
  }
}

// --- sensors -----------------------------------------------------------------------------------

void Rover::service_ir(uint32_t now) {
  if ((uint32_t)(now - last_ir_ms_) < IR_PERIOD_MS) return;
  last_ir_ms_ = now;
  ir_.sample(ir_next_, hw_.ir_adc(ir_next_));
  ir_next_ = (uint8_t)((ir_next_ + 1) % IR_COUNT);
  if (mode_ == FORWARD && (ir_.front_obstacle() || ir_.cliff())) stop(STOPPED);
}

void Rover::service_gyro(uint32_t now) {
  bool still_mode = mode_ == STOPPED || mode_ == USER_STOPPED || mode_ == CALIBRATING;
  if (!gyro_ok_) {
    if (still_mode && (uint32_t)(now - last_gyro_try_ms_) >= GYRO_RETRY_MS) {
      last_gyro_try_ms_ = now;
      gyro_ok_ = hw_.gyro_init();
      last_gyro_ms_ = now;
      last_rate_dps_ = 0.0f;
    }
    return;
  }
  uint32_t dt_ms = now - last_gyro_ms_;
  if (dt_ms < GYRO_PERIOD_MS) return;
  last_gyro_ms_ = now;
  int16_t raw;
  if (!hw_.gyro_read_z(raw)) {
    gyro_ok_ = false;
    last_gyro_try_ms_ = now;
    if (mode_ == TURNING || mode_ == CALIBRATING) stop(STOPPED);  // no heading, no turn
    return;
  }
  // Still: told to stand for GYRO_SETTLE_MS and no wheel moved. The reading is then all bias, and
  // the heading is held (the true rate is zero); otherwise the corrected rate is integrated.
  bool still = still_mode && (uint32_t)(now - last_motion_ms_) >= GYRO_SETTLE_MS && !enc_moved_;
  if (still) bias_.add((float)raw);
  else bias_.moved();
  // Trapezoids: the mean of this rate and the last one over the time between them. (The thesis's
  // Kalman filter on the rate only delayed it; an integral needs no smoothing.)
  float rate = (float)GYRO_SIGN * GYRO_SCALE * GYRO_DPS_PER_DIGIT * ((float)raw - bias_.mean);
  if (!still) heading_deg_ = wrap_deg(heading_deg_ + 0.5f * (last_rate_dps_ + rate) * (float)dt_ms * 0.001f);
  last_rate_dps_ = still ? 0.0f : rate;
  if (mode_ == CALIBRATING && bias_.known()) mode_ = TURNING;
  if (mode_ != TURNING) return;
  float err = wrap_deg(target_deg_ - heading_deg_);
  if (err > HEADING_TOLERANCE_DEG) set_speeds(-TURN_SPEED, TURN_SPEED);        // right: clockwise
  else if (err < -HEADING_TOLERANCE_DEG) set_speeds(TURN_SPEED, -TURN_SPEED);  // left
  else stop(STOPPED);
}

void Rover::on_encoders(uint8_t valid, int32_t d1, int32_t d2) {
  enc_moved_ = ((valid & 1) && d1 != 0) || ((valid & 2) && d2 != 0);
  if (mode_ != FORWARD && mode_ != BACKWARD) return;
  if (valid != 3) {  // one side unknown: no encoder yaw this step, anchor again after it
    enc_heading_deg_ = NAN;
    return;
  }
  // Complementary filter: the gyro's short-term heading pulled towards the encoders' over the
  // straight run (skid-steer encoder yaw is poor in turns: never used there).
  if (enc_heading_deg_ != enc_heading_deg_) enc_heading_deg_ = heading_deg_;
  enc_heading_deg_ = wrap_deg(enc_heading_deg_ + (float)(d2 - d1) / (COUNTS_PER_METRE * ENCODER_TRACK_M) / kDegToRad);
  heading_deg_ = wrap_deg(heading_deg_ + ENCODER_YAW_WEIGHT * wrap_deg(enc_heading_deg_ - heading_deg_));
}

// --- motor controller ----------------------------------------------------------------------------

void Rover::service_roboclaw(uint32_t now) {
  RoboClawLink::Status s = claw_.poll();
  if (s == RoboClawLink::BUSY) return;
  if (s == RoboClawLink::DONE || s == RoboClawLink::FAILED) {
    bool ok = s == RoboClawLink::DONE;
    uint8_t c = claw_.command();
    if (c == RC_SPEED_M1M2 && !ok) speeds_sent_ = false;  // try again at once
    if (c == RC_SET_SERIAL_TIMEOUT && ok) setup_step_ = 1;
    if (c == RC_SET_VELOCITY_PID_M1 && ok) setup_step_ = 2;
    if (c == RC_SET_VELOCITY_PID_M2 && ok) {
      setup_pending_ = false;
      setup_step_ = 0;
    }
    if (c == RC_READ_ENC_M1) {
      enc1_ok_ = ok;
      enc1_ = claw_.value();
      enc_phase_ = 1;
    } else if (c == RC_READ_ENC_M2) {
      int32_t d1, d2;
      uint8_t valid = odo_.update(enc1_ok_, enc1_, ok, claw_.value(), heading_deg_ * kDegToRad, mode_ == TURNING, d1, d2);
      on_encoders(valid, d1, d2);
      enc_phase_ = 0;
    } else if (c == RC_READ_MAIN_BATTERY) {
      battery_dv_ = ok ? (uint16_t)claw_.value() : 0;  // unanswered: unknown, not the last value
    }
    if (claw_.faulty()) claw_was_faulty_ = true;
    else if (claw_was_faulty_ && ok) {
      claw_was_faulty_ = false;
      setup_pending_ = true;  // it may have restarted: configure it again
      setup_step_ = 0;
    }
  }
  uint8_t pkt[RC_MAX_PACKET];
  if (!speeds_sent_ || m1_ != sent_m1_ || m2_ != sent_m2_ || (uint32_t)(now - last_speed_ms_) >= SPEED_REFRESH_MS) {
    sent_m1_ = m1_;
    sent_m2_ = m2_;
    speeds_sent_ = true;
    last_speed_ms_ = now;
    claw_.start_write(pkt, rc_speed_m1m2(ROBOCLAW_ADDRESS, m1_, m2_, pkt));
  } else if (enc_phase_ == 1) {
    claw_.start_read(RC_READ_ENC_M2);
  } else if (setup_pending_ && !claw_.faulty()) {
    // The serial timeout first (it stops the motors if this AVR hangs or resets), then the PID
    // of M1 and M2; the flag clears when M2 is acknowledged.
    if (setup_step_ == 0) {
      claw_.start_write(pkt, rc_serial_timeout(ROBOCLAW_ADDRESS, ROBOCLAW_SERIAL_TIMEOUT_DS, pkt));
    } else {
      uint8_t cmd = setup_step_ == 1 ? RC_SET_VELOCITY_PID_M1 : RC_SET_VELOCITY_PID_M2;
      claw_.start_write(pkt, rc_velocity_pid(ROBOCLAW_ADDRESS, cmd, PID_KD, PID_KP, PID_KI, PID_QPPS, pkt));
    }
  } else if ((uint32_t)(now - last_enc_ms_) >= ENCODER_PERIOD_MS) {
    last_enc_ms_ = now;
    claw_.start_read(RC_READ_ENC_M1);
  } else if ((uint32_t)(now - last_battery_ms_) >= BATTERY_PERIOD_MS) {
    last_battery_ms_ = now;
    claw_.start_read(RC_READ_MAIN_BATTERY);
  }
}

// --- output ----------------------------------------------------------------------------------------

void Rover::send(uint8_t type, const uint8_t* body, uint8_t n) {
  uint8_t wire[LINK_MAX_WIRE];
  uint8_t len = frame_build(type, tx_seq_++, body, n, wire);
  hw_.host_write(wire, len);
}

void Rover::telemetry_body(uint8_t* b) const {
  put_u16(b + 0, boot_id_);
  put_u32(b + 2, hw_.now_ms() - boot_ms_);
  put_f32(b + 6, odo_.x);
  put_f32(b + 10, odo_.y);
  put_f32(b + 14, heading_deg_ * kDegToRad);
  b[18] = state_code();
  put_u16(b + 19, last_cmd_);
  put_u16(b + 21, (uint16_t)(int16_t)m1_);
  put_u16(b + 23, (uint16_t)(int16_t)m2_);
  for (uint8_t i = 0; i < IR_COUNT; i++) put_u16(b + 25 + 2 * i, ir_.mm(i));
  put_u16(b + 33, flags());
  b[35] = rx_bad_;
  b[36] = rx_gaps_;
  put_u16(b + 37, (uint16_t)(int16_t)lroundf(bias_.mean * (GYRO_DPS_PER_DIGIT * 1000.0f)));
  put_u16(b + 39, battery_dv_);
}

void Rover::service_output(uint32_t now) {
  uint8_t body[TELEMETRY_BODY];
  // Room for a frame: its payload, the COBS byte and the delimiter (and a margin of one).
  if (hello_ack_pending_ && hw_.host_room() >= LINK_MIN_PAYLOAD + HELLO_ACK_BODY + 3) {
    body[0] = AROA_PROTOCOL_VERSION;
    put_u16(body + 1, boot_id_);
    body[3] = reset_cause_;
    body[4] = TELEMETRY_PERIOD_MS;
    put_u16(body + 5, WATCHDOG_MS);
    put_u16(body + 7, COMMAND_MAX_AGE_MS);
    send(MSG_HELLO_ACK, body, HELLO_ACK_BODY);
    hello_ack_pending_ = false;
  }
  while (acks_ && hw_.host_room() >= LINK_MIN_PAYLOAD + ACK_BODY + 3) {
    put_u16(body, ack_id_[0]);
    body[2] = ack_result_[0];
    send(MSG_ACK, body, ACK_BODY);
    drop_oldest_ack();
  }
  if ((int32_t)(now - next_telemetry_ms_) < 0) return;
  if (hello_ack_pending_ || acks_ || hw_.host_room() < LINK_MIN_PAYLOAD + TELEMETRY_BODY + 3) return;  // next pass
  next_telemetry_ms_ += TELEMETRY_PERIOD_MS;
  if ((int32_t)(now - next_telemetry_ms_) > TELEMETRY_PERIOD_MS) next_telemetry_ms_ = now + TELEMETRY_PERIOD_MS;
  telemetry_body(body);
  send(MSG_TELEMETRY, body, TELEMETRY_BODY);
}
