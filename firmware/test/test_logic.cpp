// Host tests of the rover firmware's logic (g++): codec and CRCs, RoboClaw packets byte for byte,
// odometry and its glitch filter, the gyro bias, the heading, turns, FORWARD and
// BACKWARD, the watchdog, IR stops and the link behaviour (duplicates, stale commands), through a
// fake hardware layer that plays the RoboClaw, gyro and rangers on a rover with a true heading.
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <deque>
#include <string>
#include <vector>

#include "bytes.h"
#include "crc16.h"
#include "crc32c.h"
#include "gyro_filter.h"
#include "ir_rangers.h"
#include "link_codec.h"
#include "odometry.h"
#include "roboclaw.h"
#include "rover.h"

static int passed = 0, failed = 0;
#define CHECK(cond) check((cond), #cond, __FILE__, __LINE__)
static void check(bool ok, const char* what, const char* file, int line) {
  if (ok) {
    passed++;
  } else {
    failed++;
    printf("FAIL %s:%d: %s\n", file, line, what);
  }
}
#define CHECK_NEAR(a, b, tol) CHECK(fabs((double)(a) - (double)(b)) <= (tol))

typedef std::vector<uint8_t> Bytes;
static Bytes hex(const char* s) {
  Bytes out;
  unsigned v;
  int n;
  while (sscanf(s, " %2x%n", &v, &n) == 1) {
    out.push_back((uint8_t)v);
    s += n;
  }
  return out;
}
static Bytes bytes(const uint8_t* p, size_t n) { return Bytes(p, p + n); }

// --- a fake hardware layer ------------------------------------------------------------------

struct FakeHardware : Hardware {
  uint32_t t = 1000;
  std::deque<uint8_t> host_in;
  Bytes host_out;
  uint8_t room = 64;
  // RoboClaw
  bool claw_present = true;
  bool claw_corrupt_enc1 = false;
  std::deque<uint8_t> claw_in;
  std::vector<Bytes> claw_packets;
  int32_t speed1 = 0, speed2 = 0;
  double enc1 = 0, enc2 = 0;
  uint32_t enc1_glitch = 0;
  int battery_dv = 124;        // ReadMainBatteryVoltage's answer, tenths of a volt; < 0: no answer
  bool battery_corrupt = false;  // its CRC is wrong
  // Gyro: the rate follows the motors (clockwise when M1 backs and M2 drives).
  bool gyro_present = true;
  int16_t gyro_bias = 12;
  double gyro_dps_at_turn_speed = 45.0;
  uint32_t coast_ms = 0;  // the rover turns on, slowing down, this long after the motors are told to stop
  double coast_dps = 0;
  uint32_t coast_from = 0;
  uint16_t adc[4] = {70, 70, 420, 420};  // nothing within 80 cm ahead, floor at about 12 cm
  // Driving straight the rover also yaws this much (clockwise); both wheels' counts show it.
  double drive_yaw_dps = 0;
  double true_deg = 0;  // the rover's true heading, clockwise

  uint32_t spin_from = 0;  // when the motors were told to turn (they speed up over coast_ms)
  double true_rate_dps() {
    double dps = 0;
    if (speed1 < 0 && speed2 > 0) dps = gyro_dps_at_turn_speed;
    else if (speed1 > 0 && speed2 < 0) dps = -gyro_dps_at_turn_speed;
    else if (speed1 != 0 && speed1 == speed2) dps = drive_yaw_dps;
    if (dps != 0 && speed1 != speed2) {
      if (coast_from + 1 < t) spin_from = t;  // a turn starts
      if (t - spin_from < coast_ms) dps *= (double)(t - spin_from) / coast_ms;
      coast_dps = dps;
      coast_from = t;
    } else if (dps == 0 && t - coast_from < coast_ms) {
      dps = coast_dps * (1.0 - (double)(t - coast_from) / coast_ms);  // the motors slow down
    }
    return dps;
  }

  uint32_t now_ms() override { return t; }
  int16_t host_read() override {
    if (host_in.empty()) return -1;
    uint8_t b = host_in.front();
    host_in.pop_front();
    return b;
  }
  uint8_t host_room() override { return room; }
  void host_write(const uint8_t* d, uint8_t n) override { host_out.insert(host_out.end(), d, d + n); }
  void claw_write(const uint8_t* d, uint8_t n) override {
    Bytes pkt(d, d + n);
    claw_packets.push_back(pkt);
    if (!claw_present) return;
    uint8_t cmd = pkt[1];
    if (cmd == RC_READ_ENC_M1 || cmd == RC_READ_ENC_M2) {
      uint32_t v = cmd == RC_READ_ENC_M1 ? (uint32_t)(int32_t)enc1 + enc1_glitch : (uint32_t)(int32_t)enc2;
      uint8_t r[7];
      put_be32(r, v);
      r[4] = 0;
      uint16_t crc = crc16(r, 5, crc16(d, 2));
      if (cmd == RC_READ_ENC_M1 && claw_corrupt_enc1) crc ^= 1;
      r[5] = crc >> 8;
      r[6] = (uint8_t)crc;
      claw_in.insert(claw_in.end(), r, r + 7);
      return;
    }
    if (cmd == RC_READ_MAIN_BATTERY) {
      if (battery_dv < 0) return;
      uint8_t r[4] = {(uint8_t)(battery_dv >> 8), (uint8_t)battery_dv, 0, 0};
      uint16_t crc = crc16(r, 2, crc16(d, 2));
      if (battery_corrupt) crc ^= 0x100;
      r[2] = crc >> 8;
      r[3] = (uint8_t)crc;
      claw_in.insert(claw_in.end(), r, r + 4);
      return;
    }
    uint16_t crc = crc16(d, n - 2);
    if (((uint16_t)d[n - 2] << 8 | d[n - 1]) != crc) return;  // a real RoboClaw stays silent
    if (cmd == RC_SPEED_M1M2) {
      speed1 = (int32_t)get_be32(d + 2);
      speed2 = (int32_t)get_be32(d + 6);
    }
    claw_in.push_back(0xFF);
  }
  int16_t claw_read() override {
    if (claw_in.empty()) return -1;
    uint8_t b = claw_in.front();
    claw_in.pop_front();
    return b;
  }
  bool gyro_init() override { return gyro_present; }
  bool gyro_read_z(int16_t& z) override {
    if (!gyro_present) return false;
    double dps = true_rate_dps();
    z = (int16_t)lround(dps / GYRO_DPS_PER_DIGIT / GYRO_SCALE) + gyro_bias;
    return true;
  }
  uint16_t ir_adc(uint8_t i) override { return adc[i]; }

  void step_ms() {
    t++;
    double dps = true_rate_dps();
    true_deg += dps * 0.001;
    enc1 += speed1 * 0.001;
    enc2 += speed2 * 0.001;
    if (speed1 != 0 && speed1 == speed2) {  // a straight run's yaw: the left side a little ahead
      double diff = dps * M_PI / 180.0 * ENCODER_TRACK_M * COUNTS_PER_METRE * 0.001;
      enc2 += diff / 2;
      enc1 -= diff / 2;
    }
  }
};

// The host side of the link inside the test: frames to the rover, decoded frames back.
struct Host {
  FakeHardware& hw;
  uint16_t seq = 0;
  uint32_t clock_offset = 123456;  // the host's ms clock is not the rover's
  uint32_t ms() const { return hw.t + clock_offset; }
  FrameReader reader;
  struct Msg {
    uint8_t type;
    uint16_t seq;
    Bytes body;
  };
  std::vector<Msg> got;
  explicit Host(FakeHardware& h) : hw(h) {}
  void send(uint8_t type, const Bytes& body) {
    uint8_t wire[LINK_MAX_WIRE];
    uint8_t n = frame_build(type, seq++, body.data(), (uint8_t)body.size(), wire);
    hw.host_in.insert(hw.host_in.end(), wire, wire + n);
  }
  void hello(uint8_t version = AROA_PROTOCOL_VERSION) {
    Bytes b(HELLO_BODY);
    b[0] = version;
    put_u32(&b[1], ms());
    send(MSG_HELLO, b);
  }
  void heartbeat() {
    Bytes b(HEARTBEAT_BODY);
    put_u32(&b[0], ms());
    send(MSG_HEARTBEAT, b);
  }
  // age_ms: how long ago the host issued it (a resend keeps its first stamp)
  void command(uint16_t id, uint8_t cmd, float param = 0, uint32_t age_ms = 0) {
    Bytes b(COMMAND_BODY);
    put_u16(&b[0], id);
    b[2] = cmd;
    put_f32(&b[3], param);
    put_u32(&b[7], ms() - age_ms);
    send(MSG_COMMAND, b);
  }
  void drain() {
    Frame f;
    for (uint8_t c : hw.host_out)
      if (reader.feed(c, f) == FrameReader::FRAME) got.push_back(Msg{f.type, f.seq, bytes(f.body, f.body_len)});
    hw.host_out.clear();
  }
  const Msg* last(uint8_t type) {
    drain();
    for (size_t i = got.size(); i-- > 0;)
      if (got[i].type == type) return &got[i];
    return nullptr;
  }
  size_t count(uint8_t type) {
    drain();
    size_t n = 0;
    for (auto& m : got) n += m.type == type;
    return n;
  }
};

struct Rig {
  FakeHardware hw;
  Rover rover{hw};
  Host host{hw};
  explicit Rig(bool gyro = true, bool claw = true) {
    hw.gyro_present = gyro;
    hw.claw_present = claw;
    hw.host_in.push_back(0);  // the host's opening delimiter
    rover.begin(42, 1);
  }
  // Run for ms milliseconds, one poll per ms; a heartbeat every `hb` ms if hb > 0.
  void run(uint32_t ms, uint32_t hb = 0) {
    for (uint32_t i = 0; i < ms; i++) {
      if (hb && i % hb == 0) host.heartbeat();
      hw.step_ms();
      rover.poll();
    }
  }
  uint16_t tele_flags() {
    const Host::Msg* m = host.last(MSG_TELEMETRY);
    return m ? get_u16(&m->body[33]) : 0xFFFF;
  }
  int ack_result(uint16_t id) {
    host.drain();
    for (size_t i = host.got.size(); i-- > 0;)
      if (host.got[i].type == MSG_ACK && get_u16(&host.got[i].body[0]) == id) return host.got[i].body[2];
    return -1;
  }
  // Handshake, and long enough for every IR ranger to have been read once.
  void connect() {
    host.hello();
    run(60);
  }
};

// --- tests -------------------------------------------------------------------------------------

static void test_crc_and_roboclaw_packets() {
  CHECK(crc16((const uint8_t*)"123456789", 9) == 0x31C3);
  CHECK(crc32c((const uint8_t*)"123456789", 9) == 0xE3069283UL);  // the CRC-32C check value
  CHECK(crc32c(nullptr, 0) == 0);
  uint8_t p[RC_MAX_PACKET];
  // The vendor library's vectors (SOURCES.md): SpeedM1(0x80, 1000) and ResetEncoders(0x80), whose
  // CRC (high byte first) is the one every packet here ends in.
  Bytes speed_m1 = hex("80 23 00 00 03 e8 1b 33"), reset_enc = hex("80 14 49 2d");
  CHECK(crc16(speed_m1.data(), 6) == 0x1b33 && get_be32(&speed_m1[2]) == 1000);
  CHECK(crc16(reset_enc.data(), 2) == 0x492d);
  uint8_t n = rc_speed_m1m2(0x80, 1000, -2500, p);  // SpeedM1's layout, then M2's speed
  CHECK(n == 12 && bytes(p, 10) == hex("80 25 00 00 03 e8 ff ff f6 3c"));
  CHECK(crc16(p, 10) == ((uint16_t)p[10] << 8 | p[11]));
  n = rc_speed_m1m2(0x80, 3000, -3000, p);
  CHECK(n == 12 && p[1] == 37 && get_be32(p + 2) == 3000 && (int32_t)get_be32(p + 6) == -3000);
  CHECK(crc16(p, 10) == ((uint16_t)p[10] << 8 | p[11]));
  CHECK(bytes(p, rc_serial_timeout(0x80, 5, p)).size() == 5 && p[1] == 14 && p[2] == 5);
  CHECK(crc16(p, 3) == ((uint16_t)p[3] << 8 | p[4]));
  n = rc_velocity_pid(0x80, RC_SET_VELOCITY_PID_M1, 0x4000, 0x10000, 0x8000, 44000, p);
  CHECK(n == 20 && get_be32(p + 2) == 0x4000 && get_be32(p + 6) == 0x10000 && get_be32(p + 14) == 44000);
  // A ReadEncM1 reply: value 0x00012345, status 0, CRC over 80 10 and the data
  uint8_t r[7] = {0x00, 0x01, 0x23, 0x45, 0x00, 0, 0};
  uint16_t crc = crc16(r, 5, crc16(hex("80 10").data(), 2));
  r[5] = crc >> 8;
  r[6] = (uint8_t)crc;
  uint32_t v = 0;
  CHECK(rc_parse_encoder(0x80, RC_READ_ENC_M1, r, v) && v == 0x12345);
  CHECK(!rc_parse_encoder(0x80, RC_READ_ENC_M2, r, v));  // CRC covers the command too
  r[2] ^= 0x10;
  CHECK(!rc_parse_encoder(0x80, RC_READ_ENC_M1, r, v));
  // ReadMainBatteryVoltage (command 24): the request is [0x80, 0x18]; the reply is the voltage in
  // tenths of a volt, high byte first, then CRC-16/XMODEM over 80 18 and the two data bytes
  // (computed independently with drivers/protocol.py's crc16_xmodem).
  uint16_t dv = 0;
  CHECK(RC_READ_MAIN_BATTERY == 0x18);
  CHECK(rc_parse_battery(0x80, hex("00 7c 88 e1").data(), dv) && dv == 124);   // 12.4 V
  CHECK(rc_parse_battery(0x80, hex("00 a8 03 18").data(), dv) && dv == 168);   // 16.8 V
  CHECK(!rc_parse_battery(0x80, hex("00 7d 88 e1").data(), dv));               // a data bit flipped
  CHECK(!rc_parse_battery(0x81, hex("00 7c 88 e1").data(), dv));               // another address
}

static void test_frame_vectors() {
  // The same vectors as tests/drivers/test_protocol.py
  uint8_t w[LINK_MAX_WIRE];
  uint8_t hb[HEARTBEAT_BODY];
  put_u32(hb, 1000);
  CHECK(bytes(w, frame_build(MSG_HEARTBEAT, 1, hb, HEARTBEAT_BODY, w)) == hex("03 03 01 03 e8 03 01 05 6a 94 05 3a 00"));
  uint8_t hello[HELLO_BODY] = {2, 0, 0, 0, 0};
  CHECK(bytes(w, frame_build(MSG_HELLO, 0, hello, HELLO_BODY, w)) == hex("02 01 01 02 02 01 01 01 05 a7 02 10 4d 00"));
  hello[0] = 3;
  CHECK(bytes(w, frame_build(MSG_HELLO, 0, hello, HELLO_BODY, w)) == hex("02 01 01 02 03 01 01 01 05 0b 6d 01 75 00"));
  uint8_t body[COMMAND_BODY];
  put_u16(body, 1);
  body[2] = CMD_FORWARD;
  put_f32(body + 3, 0.0f);
  put_u32(body + 7, 1234);
  CHECK(bytes(w, frame_build(MSG_COMMAND, 7, body, COMMAND_BODY, w)) ==
        hex("03 02 07 02 01 02 02 01 01 01 03 d2 04 01 05 52 4e ef 7a 00"));
  uint8_t ack[ACK_BODY] = {1, 0, ACK_TAKEN};
  CHECK(bytes(w, frame_build(MSG_ACK, 2, ack, ACK_BODY, w)) == hex("03 82 02 02 01 01 05 ed 12 75 9c 00"));
  // The schema bytes of PROTOCOL.md
  uint8_t schema = 0, len = 0;
  CHECK(link_schema(MSG_TELEMETRY, schema, len) && schema == 0xbb && len == TELEMETRY_BODY);
  CHECK(!link_schema(0x00, schema, len) && !link_schema(0x04, schema, len));
  // Leading zero bytes change the CRC (CRC-16/XMODEM's init of 0 did not see them)
  uint8_t a[] = {0x83, 0x01, 0x00}, b[] = {0x00, 0x00, 0x83, 0x01, 0x00};
  CHECK(crc32c(b, 5) != crc32c(a, 3) && crc16(b, 5) == crc16(a, 3));

  FrameReader rd;
  Frame f;
  int frames = 0;
  Bytes stream = hex("55 66 00");  // a partial frame before the first delimiter is dropped
  Bytes cmd = hex("03 02 07 02 01 02 02 01 01 01 03 d2 04 01 05 52 4e ef 7a 00");
  stream.insert(stream.end(), cmd.begin(), cmd.end());
  int rejected = 0;
  for (uint8_t b : stream) {
    FrameReader::Result r = rd.feed(b, f);
    if (r == FrameReader::FRAME) {
      frames++;
      CHECK(f.type == MSG_COMMAND && f.seq == 7 && f.body_len == COMMAND_BODY && get_u16(f.body) == 1);
    }
    rejected += r == FrameReader::REJECTED;
  }
  CHECK(frames == 1 && rejected == 0);
  // A good frame right at the start is kept
  FrameReader fresh;
  frames = 0;
  for (uint8_t b : cmd) frames += fresh.feed(b, f) == FrameReader::FRAME;
  CHECK(frames == 1);

  // Every single-bit error in the command frame is rejected, and the next frame still decodes.
  int accepted_bad = 0, recovered = 0;
  for (size_t i = 0; i + 1 < cmd.size(); i++) {
    for (int bit = 0; bit < 8; bit++) {
      FrameReader r2;
      r2.feed(0, f);
      Bytes bad = cmd;
      bad[i] ^= (uint8_t)(1 << bit);
      for (uint8_t b : bad) accepted_bad += r2.feed(b, f) == FrameReader::FRAME;
      for (uint8_t b : cmd) recovered += r2.feed(b, f) == FrameReader::FRAME;
    }
  }
  CHECK(accepted_bad == 0);
  CHECK(recovered == (int)(cmd.size() - 1) * 8);

  // Garbage without delimiters longer than a frame, then a good frame
  FrameReader r3;
  r3.feed(0, f);
  int res = 0;
  for (int i = 0; i < 300; i++) res += r3.feed(0x5A, f) != FrameReader::NOTHING;
  CHECK(res == 0 && r3.feed(0, f) == FrameReader::REJECTED);
  frames = 0;
  for (uint8_t b : cmd) frames += r3.feed(b, f) == FrameReader::FRAME;
  CHECK(frames == 1);
}

static void test_cobs_round_trip() {
  uint32_t seed = 12345;
  int ok = 0;
  for (int trial = 0; trial < 500; trial++) {
    uint8_t in[LINK_MAX_PAYLOAD], enc[LINK_MAX_WIRE];
    uint8_t n = (uint8_t)(trial % LINK_MAX_PAYLOAD);
    for (uint8_t i = 0; i < n; i++) {
      seed = seed * 1103515245u + 12345u;
      in[i] = (seed >> 16) % 4 == 0 ? 0 : (uint8_t)(seed >> 8);
    }
    uint8_t m = cobs_encode(in, n, enc);
    bool no_zero = memchr(enc, 0, m) == nullptr;
    int16_t back = cobs_decode(enc, m);
    ok += no_zero && back == n && memcmp(enc, in, n) == 0;
  }
  CHECK(ok == 500);
  uint8_t bad[] = {0x05, 0x11, 0x22};  // the block claims more bytes than there are
  CHECK(cobs_decode(bad, 3) == -1);
}

// One pair of reads; the moved-counts outputs are checked where they matter (the heading tests).
static uint8_t upd(Odometry& o, bool ok1, uint32_t e1, bool ok2, uint32_t e2, float h, bool turning) {
  int32_t d1, d2;
  return o.update(ok1, e1, ok2, e2, h, turning, d1, d2);
}

static void test_odometry_and_glitch_filter() {
  Odometry o;
  upd(o, true, 1000, true, 1000, 0, false);  // first reading: reference only
  CHECK(o.x == 0 && o.y == 0 && o.pose_valid());
  upd(o, true, 1000 + 27700, true, 1000 + 27700 / 2 * 2, 0, false);  // 1 m in two reads? no: one
  CHECK(!o.e1.valid && !o.e2.valid && !o.pose_valid() && o.y == 0);  // 27700 > 15000: both glitches
  Odometry a;
  upd(a, true, 0, true, 0, 0, false);
  for (int i = 1; i <= 10; i++) upd(a, true, 2770u * i, true, 2770u * i, 0, false);
  CHECK_NEAR(a.y, 1.0, 1e-4);
  CHECK_NEAR(a.x, 0.0, 1e-6);
  // Encoder 1 glitches by 2^24 (the thesis's corruption): encoder 2 alone carries the distance.
  upd(a, true, 27700u + (1u << 24), true, 27700u + 2770u, 0, false);
  CHECK(!a.e1.valid && a.e2.valid && a.pose_valid());
  CHECK_NEAR(a.y, 1.1, 1e-4);
  upd(a, true, 27700u + 2 * 2770u, true, 27700u + 2 * 2770u, 0, false);  // encoder 1 fine again
  CHECK(a.e1.valid && a.e2.valid);
  CHECK_NEAR(a.y, 1.2, 1e-4);
  // A failed read (CRC) on both: the pose stays and is invalid
  upd(a, false, 0, false, 0, 0, false);
  CHECK(!a.pose_valid());
  CHECK_NEAR(a.y, 1.2, 1e-4);
  // Heading 90 deg (clockwise from +y): moving forward increases x
  upd(a, true, 27700u + 3 * 2770u, true, 27700u + 3 * 2770u, (float)(M_PI / 2), false);
  CHECK_NEAR(a.x, 0.1, 1e-4);
  CHECK_NEAR(a.y, 1.2, 1e-4);
  // Spinning in place with one encoder invalid says nothing about translation
  float x0 = a.x, y0 = a.y;
  upd(a, false, 0, true, 27700u + 4 * 2770u, (float)(M_PI / 2), true);
  CHECK(a.x == x0 && a.y == y0);
  // Both sides opposite while spinning: no translation
  Odometry s;
  upd(s, true, 0, true, 0, 0, true);
  upd(s, true, (uint32_t)-2000, true, 2000, 0, true);
  CHECK_NEAR(s.y, 0.0, 1e-6);
  // Stuck far away (RoboClaw restarted at 0): re-based after ENCODER_REBASE_READS reads
  Odometry r;
  upd(r, true, 500000, true, 500000, 0, false);
  for (int i = 0; i < ENCODER_REBASE_READS; i++) upd(r, true, 100u * i, true, 500000 + 100u * i, 0, false);
  upd(r, true, 100u * ENCODER_REBASE_READS, true, 500000 + 100u * ENCODER_REBASE_READS, 0, false);
  CHECK(r.e1.valid);
  // Counter wrap-around across 2^32 is an ordinary small step
  Odometry w;
  upd(w, true, 0xFFFFFF00u, true, 0xFFFFFF00u, 0, false);
  upd(w, true, 0x00000100u, true, 0x00000100u, 0, false);
  CHECK(w.e1.valid && w.e2.valid);
  CHECK_NEAR(w.y, 512.0 / 27700.0, 1e-6);
}

static void test_gyro_bias() {
  GyroBias c;
  c.reset();
  const float samples[] = {10, 12, 14, 12, 10, 12, 14, 12};
  for (float s : samples) c.add(s);
  CHECK_NEAR(c.mean, 12.0, 1e-5);
  CHECK(!c.known());
  c.moved();  // a motion before the bias is known forgets nothing
  CHECK(c.n == 8);
  for (int i = 0; i < GYRO_BIAS_MIN_SAMPLES; i++) c.add(12);
  CHECK(c.known());
  // Past the window the mean follows a new bias exponentially (weight 1 / GYRO_BIAS_WINDOW)
  GyroBias d;
  d.reset();
  for (int i = 0; i < 1000; i++) d.add(10);
  CHECK(d.n == GYRO_BIAS_WINDOW);
  for (int i = 0; i < GYRO_BIAS_WINDOW; i++) d.add(20);
  CHECK_NEAR(d.mean, 20 - 10 * pow(1 - 1.0 / GYRO_BIAS_WINDOW, GYRO_BIAS_WINDOW), 0.01);
  // After a motion the old bias counts as GYRO_BIAS_PRIOR readings: a rest of k readings at a
  // new bias moves it by k / (GYRO_BIAS_PRIOR + k), a plain mean of the old and the new.
  GyroBias e;
  e.reset();
  for (int i = 0; i < 1000; i++) e.add(10);
  e.moved();
  CHECK(e.n == GYRO_BIAS_PRIOR && e.known() && e.mean == 10.0f);
  for (int i = 0; i < 10; i++) e.add(20);  // a 0.4 s rest
  CHECK_NEAR(e.mean, 10 + 10 * 10.0 / (GYRO_BIAS_PRIOR + 10), 1e-4);
  // A long rest: the weight grows with the time stood still, the old bias is all but gone (the
  // former fixed 1/250 weight kept 1 - 1/e of it after 10 s)
  for (int i = 0; i < GYRO_BIAS_WINDOW - GYRO_BIAS_PRIOR - 10; i++) e.add(20);  // 9 s in all
  CHECK(e.n == GYRO_BIAS_WINDOW);
  CHECK_NEAR(e.mean, 20 - 10 * (double)GYRO_BIAS_PRIOR / GYRO_BIAS_WINDOW, 1e-3);
  // The mean of a rest of noisy readings is the plain mean of that rest, weighted with the prior
  GyroBias f;
  f.reset();
  for (int i = 0; i < 300; i++) f.add(0);
  f.moved();
  double sum = 0;
  for (int i = 0; i < 100; i++) {
    float z = (float)((i * 7) % 11) - 5.0f + 30.0f;  // mean 30 over each 11, spread +-5
    sum += z;
    f.add(z);
  }
  CHECK_NEAR(f.mean, sum / (GYRO_BIAS_PRIOR + 100), 1e-3);
}

static void test_ir_rangers() {
  CHECK(gp2d12_mm(48000 / 100 + 20) == 100);  // 10 cm
  CHECK(gp2d12_mm(80) == 0 && gp2d12_mm(600) == 0);
  CHECK_NEAR(gp2d12_mm(420), 120, 1);
  IrRangers ir;
  CHECK(ir.front_obstacle() && ir.cliff());  // unknown until read
  for (int k = 0; k < 2; k++)
    for (uint8_t i = 0; i < 4; i++) ir.sample(i, i < 2 ? 70 : 420);
  CHECK(!ir.front_obstacle() && !ir.cliff() && !ir.fault());
  ir.sample(0, 320);  // 16 cm ahead
  CHECK(!ir.front_obstacle());  // needs IR_CONFIRM readings
  ir.sample(0, 320);
  CHECK(ir.front_obstacle() && ir.mm(0) == 160);
  // Nearer than the fit's 10 cm (mm 0) and up to the electrical limit: blocked
  for (uint16_t adc : {260, 501, 530, 560, 561, 600, 700}) {
    IrRangers near;
    near.sample(1, adc);
    near.sample(1, adc);
    near.sample(0, 70);
    near.sample(0, 70);
    CHECK(near.front_obstacle() && !near.fault());
  }
  IrRangers edge;  // just beyond 20 cm: clear
  for (int k = 0; k < 2; k++)
    for (uint8_t i = 0; i < 4; i++) edge.sample(i, i < 2 ? IR_FRONT_STOP_ADC - 1 : 420);
  CHECK(!edge.front_obstacle() && IR_FRONT_STOP_ADC == 260);
  ir.sample(3, 100);  // down ranger reads 60 cm: a step down
  ir.sample(3, 100);
  CHECK(ir.cliff());
  ir.sample(2, 0);  // unplugged
  CHECK(ir.fault());
}

static void test_boot_telemetry_and_handshake() {
  Rig rig;
  rig.run(1000);
  // The RoboClaw is set up to stop by itself 0.5 s after the last packet, then the PID
  std::vector<uint8_t> setup;
  for (auto& p : rig.hw.claw_packets)
    if (p[1] == RC_SET_SERIAL_TIMEOUT || p[1] == RC_SET_VELOCITY_PID_M1 || p[1] == RC_SET_VELOCITY_PID_M2) setup.push_back(p[1]);
  CHECK(setup == (std::vector<uint8_t>{RC_SET_SERIAL_TIMEOUT, RC_SET_VELOCITY_PID_M1, RC_SET_VELOCITY_PID_M2}));
  for (auto& p : rig.hw.claw_packets)
    if (p[1] == RC_SET_SERIAL_TIMEOUT) CHECK(p[2] == ROBOCLAW_SERIAL_TIMEOUT_DS && p[2] * 100 > SPEED_REFRESH_MS);
  size_t n = rig.host.count(MSG_TELEMETRY);
  CHECK(n >= 24 && n <= 26);  // 25 Hz
  CHECK(rig.tele_flags() & F_NO_HOST);
  rig.host.command(1, CMD_FORWARD);
  rig.run(10);
  CHECK(rig.ack_result(1) == ACK_NO_HANDSHAKE);
  CHECK(rig.rover.mode() == Rover::STOPPED && rig.hw.speed1 == 0);
  rig.connect();
  const Host::Msg* h = rig.host.last(MSG_HELLO_ACK);
  CHECK(h && h->body.size() == HELLO_ACK_BODY && h->body[0] == AROA_PROTOCOL_VERSION && get_u16(&h->body[1]) == 42 &&
        h->body[3] == 1 && h->body[4] == 40 && get_u16(&h->body[5]) == 500 && get_u16(&h->body[7]) == COMMAND_MAX_AGE_MS);
  CHECK(!(rig.tele_flags() & F_NO_HOST));
  // Telemetry fields
  const Host::Msg* t = rig.host.last(MSG_TELEMETRY);
  CHECK(t && t->body.size() == TELEMETRY_BODY && get_u16(&t->body[0]) == 42);
  CHECK(get_u32(&t->body[2]) > 1000 && t->body[18] == CMD_STOP);
  // Rover frames count up one by one
  bool consecutive = true;
  for (size_t i = 1; i < rig.host.got.size(); i++)
    consecutive &= (uint16_t)(rig.host.got[i].seq - rig.host.got[i - 1].seq) == 1;
  CHECK(consecutive);
}

static void test_forward_watchdog_and_heartbeats() {
  Rig rig;
  rig.connect();
  rig.host.command(1, CMD_FORWARD);
  rig.run(50);
  CHECK(rig.ack_result(1) == ACK_TAKEN);
  CHECK(rig.rover.mode() == Rover::FORWARD && rig.hw.speed1 == FORWARD_SPEED && rig.hw.speed2 == FORWARD_SPEED);
  const Host::Msg* t = rig.host.last(MSG_TELEMETRY);
  CHECK(get_u16(&t->body[19]) == 1 && t->body[18] == CMD_FORWARD && (int16_t)get_u16(&t->body[21]) == FORWARD_SPEED);
  // Heartbeats every 100 ms keep it going for 2 s
  rig.run(2000, 100);
  CHECK(rig.rover.mode() == Rover::FORWARD && !(rig.tele_flags() & F_WATCHDOG_STOP));
  CHECK_NEAR(rig.rover.odometry().y, 2.05 * FORWARD_SPEED / COUNTS_PER_METRE, 0.01);
  // Silence after one last heartbeat: stopped within the watchdog time, and reported
  rig.host.heartbeat();
  rig.run(WATCHDOG_MS - 5);
  CHECK(rig.rover.mode() == Rover::FORWARD);
  rig.run(20);
  CHECK(rig.rover.mode() == Rover::STOPPED && rig.rover.speed_right() == 0);
  rig.run(20);
  CHECK(rig.hw.speed1 == 0 && rig.hw.speed2 == 0);  // the RoboClaw has been told
  uint16_t f = rig.tele_flags();
  CHECK((f & F_WATCHDOG_STOP) && (f & F_HOST_SILENT));
  // Heartbeats alone do not restart it; the flag stays until a command is taken
  rig.run(300, 100);
  CHECK(rig.rover.mode() == Rover::STOPPED && (rig.tele_flags() & F_WATCHDOG_STOP) && !(rig.tele_flags() & F_HOST_SILENT));
  rig.host.command(2, CMD_STOP);
  rig.run(50, 100);
  CHECK(!(rig.tele_flags() & F_WATCHDOG_STOP) && rig.rover.last_command_id() == 2);
}

static void test_turn_to_heading() {
  Rig rig;
  rig.connect();
  rig.run(100, 100);
  rig.host.command(1, CMD_TURN_RIGHT, 90.0f);
  rig.run(100, 100);
  CHECK(rig.ack_result(1) == ACK_TAKEN);
  CHECK(rig.rover.mode() == Rover::CALIBRATING && rig.hw.speed1 == 0);
  CHECK(rig.tele_flags() & F_CALIBRATING);
  CHECK(rig.host.last(MSG_TELEMETRY)->body[18] == CMD_TURN_RIGHT);
  // Just after boot no bias is known: 1 s of still readings first (from GYRO_SETTLE_MS after boot)
  CHECK(!rig.rover.gyro_bias().known());
  rig.run(1200, 100);
  CHECK(rig.rover.gyro_bias().known() && rig.rover.gyro_bias().n >= GYRO_BIAS_MIN_SAMPLES);
  CHECK_NEAR(rig.rover.gyro_bias().mean, 12.0, 1e-4);
  CHECK(rig.rover.mode() == Rover::TURNING && rig.hw.speed1 == -TURN_SPEED && rig.hw.speed2 == TURN_SPEED);
  // 45 deg/s simulated: about 2 s to 90 deg
  uint32_t waited = 0;
  while (rig.rover.mode() == Rover::TURNING && waited < 5000) {
    rig.run(10, 100);
    waited += 10;
  }
  CHECK(rig.rover.mode() == Rover::STOPPED);
  CHECK(waited > 1700 && waited < 2300);
  CHECK_NEAR(rig.rover.heading_deg(), 90.0, HEADING_TOLERANCE_DEG + 0.01);
  rig.run(50, 100);
  CHECK(rig.hw.speed1 == 0 && rig.hw.speed2 == 0);
  const Host::Msg* t = rig.host.last(MSG_TELEMETRY);
  CHECK(t->body[18] == CMD_STOP && get_u16(&t->body[19]) == 1);
  CHECK_NEAR(get_f32(&t->body[14]), M_PI / 2, 0.03);
  // The bias reported: 12 digits x 8.75 mdps
  CHECK((int16_t)get_u16(&t->body[37]) == 105);
  // Back left to -45: the short way round, anticlockwise, at once (the bias is known now)
  rig.host.command(2, CMD_TURN_LEFT, -45.0f);
  rig.run(50, 100);
  CHECK(rig.rover.mode() == Rover::TURNING && rig.hw.speed1 == TURN_SPEED && rig.hw.speed2 == -TURN_SPEED);
  CHECK(!(rig.tele_flags() & F_CALIBRATING));
  waited = 0;
  while (rig.rover.mode() == Rover::TURNING && waited < 6000) {
    rig.run(10, 100);
    waited += 10;
  }
  CHECK_NEAR(rig.rover.heading_deg(), -45.0, HEADING_TOLERANCE_DEG + 0.01);
  // A turn to where it already points is done at once
  rig.host.command(3, CMD_TURN_RIGHT, rig.rover.heading_deg() + 0.5f);
  rig.run(20, 100);
  CHECK(rig.ack_result(3) == ACK_TAKEN && rig.rover.mode() == Rover::STOPPED);
  // Across +-180: from 170 to -170 is 20 deg clockwise
  Rig wrap;
  wrap.connect();
  wrap.host.command(1, CMD_TURN_RIGHT, 170.0f);
  wrap.run(6000, 100);
  CHECK_NEAR(wrap.rover.heading_deg(), 170.0, HEADING_TOLERANCE_DEG + 0.01);
  wrap.host.command(2, CMD_TURN_RIGHT, -170.0f);
  wrap.run(100, 100);
  CHECK(wrap.hw.speed1 == -TURN_SPEED);  // clockwise, not 340 deg the other way
  wrap.run(1000, 100);
  CHECK(wrap.rover.mode() == Rover::STOPPED);
  CHECK_NEAR(wrap.rover.heading_deg(), -170.0, HEADING_TOLERANCE_DEG + 0.01);
}

static void test_turn_overshoot_is_counted() {
  // The rover turns on for 200 ms after the motors stop, slowing down from 45 deg/s: 4.5 deg, all
  // of it heading.
  Rig rig;
  rig.hw.coast_ms = 200;
  rig.connect();
  rig.host.command(1, CMD_TURN_RIGHT, 90.0f);
  rig.run(1300, 100);
  uint32_t waited = 0;
  while (rig.rover.mode() == Rover::TURNING && waited < 5000) {
    rig.run(10, 100);
    waited += 10;
  }
  rig.run(500, 100);
  CHECK_NEAR(rig.rover.heading_deg(), 94.5, 1.5);
  CHECK_NEAR(rig.rover.heading_deg(), rig.hw.true_deg, 0.5);
  float settled = rig.rover.heading_deg();
  rig.run(1000, 100);  // still: the heading is held, the readings feed the bias
  CHECK(rig.rover.heading_deg() == settled);
  CHECK_NEAR(rig.rover.gyro_bias().mean, 12.0, 1e-3);
}

static void test_turn_watchdog_and_stop_during_turn() {
  Rig rig;
  rig.connect();
  rig.host.command(1, CMD_TURN_RIGHT, 90.0f);
  rig.run(1300, 100);
  CHECK(rig.rover.mode() == Rover::TURNING);
  rig.host.command(2, CMD_STOP);  // STOP is taken mid-turn (the thesis ignored it)
  rig.run(20, 100);
  CHECK(rig.rover.mode() == Rover::STOPPED && rig.ack_result(2) == ACK_TAKEN && rig.hw.speed1 == 0);
  rig.host.command(3, CMD_TURN_LEFT, -90.0f);
  rig.run(1300, 100);
  CHECK(rig.rover.mode() == Rover::TURNING);
  rig.run(600);  // host silent mid-turn
  CHECK(rig.rover.mode() == Rover::STOPPED && (rig.tele_flags() & F_WATCHDOG_STOP));
}

static void test_gyro_missing() {
  Rig rig(false);
  rig.connect();
  CHECK(rig.tele_flags() & F_GYRO_MISSING);
  rig.host.command(1, CMD_TURN_RIGHT, 90.0f);
  rig.run(20, 100);
  CHECK(rig.ack_result(1) == ACK_REFUSED_FAULT && rig.rover.mode() == Rover::STOPPED);
  rig.host.command(2, CMD_FORWARD);  // forward needs no gyro
  rig.run(20, 100);
  CHECK(rig.ack_result(2) == ACK_TAKEN);
  // The gyro comes back: found again by the periodic retry once stopped
  rig.host.command(3, CMD_STOP);
  rig.hw.gyro_present = true;
  rig.run(GYRO_RETRY_MS + 50, 100);
  CHECK(!(rig.tele_flags() & F_GYRO_MISSING));
  // Lost mid-turn: stop, fault
  rig.host.command(4, CMD_TURN_RIGHT, 90.0f);
  rig.run(1300, 100);
  CHECK(rig.rover.mode() == Rover::TURNING);
  rig.hw.gyro_present = false;
  rig.run(60, 100);
  CHECK(rig.rover.mode() == Rover::STOPPED && (rig.tele_flags() & F_GYRO_MISSING));
}

static void test_roboclaw_absent_and_corrupt() {
  Rig rig(true, false);
  rig.connect();
  rig.run(300, 100);
  uint16_t f = rig.tele_flags();
  CHECK((f & F_ROBOCLAW_NO_ACK) && (f & F_POSE_INVALID) && (f & F_ENCODER1_INVALID));
  size_t tele = rig.host.count(MSG_TELEMETRY);
  rig.run(1000, 100);
  CHECK(rig.host.count(MSG_TELEMETRY) - tele >= 24);  // the link keeps its rate without it
  rig.host.command(1, CMD_FORWARD);
  rig.run(20, 100);
  CHECK(rig.ack_result(1) == ACK_TAKEN && rig.rover.speed_right() == FORWARD_SPEED);
  // It comes back: fault cleared, PID configured again, speeds delivered
  size_t before = rig.hw.claw_packets.size();
  rig.hw.claw_present = true;
  rig.run(300, 100);
  CHECK(!(rig.tele_flags() & F_ROBOCLAW_NO_ACK) && rig.hw.speed1 == FORWARD_SPEED);
  bool pid1 = false, pid2 = false;
  for (auto& p : rig.hw.claw_packets) {
    pid1 |= p[1] == RC_SET_VELOCITY_PID_M1;
    pid2 |= p[1] == RC_SET_VELOCITY_PID_M2;
  }
  CHECK(pid1 && pid2);
  // The serial timeout is configured again too (the RoboClaw may have restarted)
  size_t timeouts = 0;
  for (size_t i = before; i < rig.hw.claw_packets.size(); i++) timeouts += rig.hw.claw_packets[i][1] == RC_SET_SERIAL_TIMEOUT;
  CHECK(timeouts == 1);
  CHECK(!(rig.tele_flags() & F_POSE_INVALID));
  // Corrupted encoder 1 replies (CRC): encoder 1 invalid, encoder 2 carries the pose
  rig.hw.claw_corrupt_enc1 = true;
  float y0 = rig.rover.odometry().y;
  rig.run(500, 100);
  f = rig.tele_flags();
  CHECK((f & F_ENCODER1_INVALID) && !(f & F_ENCODER2_INVALID) && !(f & F_POSE_INVALID));
  CHECK_NEAR(rig.rover.odometry().y - y0, 0.5 * FORWARD_SPEED / COUNTS_PER_METRE, 0.01);
  CHECK(!(f & F_ROBOCLAW_NO_ACK));  // other replies still arrive
}

static void test_ir_stops_forward() {
  Rig rig;
  rig.connect();
  rig.run(100, 100);
  CHECK(!(rig.tele_flags() & (F_FRONT_OBSTACLE | F_CLIFF | F_IR_FAULT)));
  rig.host.command(1, CMD_FORWARD);
  rig.run(100, 100);
  CHECK(rig.rover.mode() == Rover::FORWARD);
  rig.hw.adc[1] = 400;  // 12.6 cm ahead, front-left
  rig.run(100, 100);
  CHECK(rig.rover.mode() == Rover::STOPPED && (rig.tele_flags() & F_FRONT_OBSTACLE));
  rig.host.command(2, CMD_FORWARD);
  rig.run(20, 100);
  CHECK(rig.ack_result(2) == ACK_REFUSED_FAULT && rig.rover.mode() == Rover::STOPPED);
  rig.hw.adc[1] = 70;
  rig.run(100, 100);
  rig.host.command(3, CMD_FORWARD);
  rig.run(20, 100);
  CHECK(rig.ack_result(3) == ACK_TAKEN);
  rig.hw.adc[2] = 90;  // no floor under the right side
  rig.run(100, 100);
  CHECK(rig.rover.mode() == Rover::STOPPED && (rig.tele_flags() & F_CLIFF));
  const Host::Msg* t = rig.host.last(MSG_TELEMETRY);
  CHECK(get_u16(&t->body[25]) == 0 && get_u16(&t->body[29]) == 685);  // nothing ahead; 68.5 cm down
  CHECK(get_u16(&t->body[31]) == 120);
  rig.hw.adc[3] = 5;  // unplugged ranger
  rig.run(100, 100);
  CHECK(rig.tele_flags() & F_IR_FAULT);
}

static void test_bad_frames_gaps_and_new_session() {
  Rig rig;
  rig.connect();
  const char garbage[] = "\x13\x37 garbage \x01\x02";
  rig.hw.host_in.insert(rig.hw.host_in.end(), garbage, garbage + sizeof garbage);  // ends in 0x00
  Bytes bad(7);
  put_u16(&bad[0], 9);
  bad[2] = CMD_FORWARD;
  uint8_t w[LINK_MAX_WIRE];
  uint8_t n = frame_build(MSG_COMMAND, rig.host.seq++, bad.data(), 7, w);
  w[3] ^= 0x01;  // corrupted in transit
  rig.hw.host_in.insert(rig.hw.host_in.end(), w, w + n);
  rig.run(50, 100);
  CHECK(rig.rover.rx_bad() == 2 && rig.rover.mode() == Rover::STOPPED && rig.ack_result(9) == -1);
  rig.host.seq += 3;  // three host frames lost
  rig.host.command(10, CMD_FORWARD);
  rig.run(50, 100);
  CHECK(rig.ack_result(10) == ACK_TAKEN && rig.rover.rx_gaps() == 4);  // the corrupted one and three
  const Host::Msg* t = rig.host.last(MSG_TELEMETRY);
  CHECK(t->body[35] == 2 && t->body[36] == 4);
  // A jump of 1000 frames is still a gap; more is a restart of the host, not counted
  rig.host.seq += 1000;
  rig.host.heartbeat();
  rig.run(10);
  CHECK(rig.rover.rx_gaps() == (uint8_t)(4 + 1000));
  rig.host.seq += 1001;
  rig.host.heartbeat();
  rig.run(10);
  CHECK(rig.rover.rx_gaps() == (uint8_t)(4 + 1000));
  rig.host.command(11, 9);
  rig.host.command(12, CMD_TURN_RIGHT, NAN);
  rig.run(20, 100);
  CHECK(rig.ack_result(11) == ACK_UNKNOWN_COMMAND && rig.ack_result(12) == ACK_BAD_PARAMETER);
  CHECK(rig.rover.mode() == Rover::FORWARD);
  // STOP ignores its parameter: a NaN or huge one is no reason to keep driving
  rig.host.command(13, CMD_STOP, NAN);
  rig.run(20, 100);
  CHECK(rig.ack_result(13) == ACK_TAKEN && rig.rover.mode() == Rover::STOPPED);
  rig.host.command(14, CMD_FORWARD);
  rig.host.command(15, CMD_STOPPED_BY_USER, 1e30f);
  rig.run(20, 100);
  CHECK(rig.ack_result(15) == ACK_TAKEN && rig.rover.mode() == Rover::USER_STOPPED);
  rig.host.command(16, CMD_FORWARD, INFINITY);  // a speed: refused, nothing moves
  rig.run(20, 100);
  CHECK(rig.ack_result(16) == ACK_BAD_PARAMETER && rig.rover.mode() == Rover::USER_STOPPED);
  rig.host.command(17, CMD_FORWARD);
  rig.run(20, 100);
  CHECK(rig.ack_result(17) == ACK_TAKEN && rig.rover.mode() == Rover::FORWARD);
  // A HELLO mid-run is a new host session: stop, commands counted from 0
  rig.host.hello();
  rig.run(20, 100);
  CHECK(rig.rover.mode() == Rover::STOPPED && rig.rover.last_command_id() == 0);
  CHECK(rig.host.count(MSG_HELLO_ACK) == 2);
  // A HELLO of another version mid-session disconnects: stopped, no_host, commands refused
  rig.host.command(20, CMD_FORWARD);
  rig.run(20, 100);
  CHECK(rig.rover.mode() == Rover::FORWARD);
  rig.host.hello(9);
  rig.run(50, 100);
  CHECK(rig.rover.mode() == Rover::STOPPED && (rig.tele_flags() & F_NO_HOST) && rig.host.count(MSG_HELLO_ACK) == 3);
  rig.host.command(21, CMD_FORWARD);
  rig.run(20, 100);
  CHECK(rig.ack_result(21) == ACK_NO_HANDSHAKE && rig.rover.mode() == Rover::STOPPED);
  rig.host.hello();
  rig.run(50, 100);
  CHECK(!(rig.tele_flags() & F_NO_HOST));
  // A full TX buffer delays telemetry; it is never written partially
  rig.hw.room = 10;
  size_t tele = rig.host.count(MSG_TELEMETRY);
  rig.run(200, 100);
  CHECK(rig.host.count(MSG_TELEMETRY) == tele);
  rig.hw.room = 64;
  rig.run(100, 100);
  CHECK(rig.host.count(MSG_TELEMETRY) > tele);
  // More commands than the ACK queue holds while the line is full: the oldest ACKs are dropped
  rig.hw.room = 5;
  for (uint16_t id = 31; id <= 36; id++) rig.host.command(id, CMD_STOP);
  rig.run(20);
  size_t acks = rig.host.count(MSG_ACK);
  rig.hw.room = 64;
  rig.run(20);
  CHECK(rig.host.count(MSG_ACK) == acks + ACK_QUEUE);
  CHECK(rig.ack_result(32) == -1 && rig.ack_result(33) == ACK_TAKEN && rig.ack_result(36) == ACK_TAKEN);
}

static void test_forward_and_backward_speeds() {
  Rig rig;
  rig.connect();
  rig.host.command(1, CMD_FORWARD, 0.2f);
  rig.run(30, 100);
  CHECK(rig.ack_result(1) == ACK_TAKEN && rig.hw.speed1 == 5540 && rig.hw.speed2 == 5540);
  rig.host.command(2, CMD_FORWARD, 0.0f);  // 0: the default 0.1 m/s
  rig.run(30, 100);
  CHECK(rig.hw.speed1 == FORWARD_SPEED && rig.hw.speed1 == lroundf(DEFAULT_FORWARD_MPS * COUNTS_PER_METRE));
  const float bad[] = {0.31f, -0.05f, NAN, INFINITY, -INFINITY};
  uint16_t id = 3;
  for (float v : bad) {
    rig.host.command(id, CMD_FORWARD, v);
    rig.host.command(id + 1, CMD_BACKWARD, v);
    rig.run(30, 100);
    CHECK(rig.ack_result(id) == ACK_BAD_PARAMETER && rig.ack_result(id + 1) == ACK_BAD_PARAMETER);
    CHECK(rig.rover.mode() == Rover::FORWARD && rig.hw.speed1 == FORWARD_SPEED);  // nothing changed
    id += 2;
  }
  rig.host.command(id, CMD_FORWARD, MAX_LINEAR_MPS);  // the limit itself is allowed
  rig.run(30, 100);
  CHECK(rig.ack_result(id++) == ACK_TAKEN && rig.hw.speed1 == lroundf(MAX_LINEAR_MPS * COUNTS_PER_METRE));
  // BACKWARD: both sides backwards, 0 = 0.05 m/s; the pose goes back along the heading
  rig.host.command(id, CMD_BACKWARD);
  rig.run(30, 100);
  CHECK(rig.ack_result(id++) == ACK_TAKEN && rig.rover.mode() == Rover::BACKWARD);
  CHECK(rig.hw.speed1 == -1385 && rig.hw.speed2 == -1385);
  CHECK(rig.host.last(MSG_TELEMETRY)->body[18] == CMD_BACKWARD);
  float y0 = rig.rover.odometry().y;
  rig.run(2000, 100);
  CHECK_NEAR(rig.rover.odometry().y - y0, -0.10, 0.005);
  // A front obstacle refuses FORWARD but not BACKWARD (the rangers look ahead), nor stops it
  rig.hw.adc[0] = 400;
  rig.run(150, 100);
  CHECK((rig.tele_flags() & F_FRONT_OBSTACLE) && rig.rover.mode() == Rover::BACKWARD);
  rig.host.command(id, CMD_FORWARD);
  rig.run(30, 100);
  CHECK(rig.ack_result(id++) == ACK_REFUSED_FAULT);
  CHECK(rig.rover.mode() == Rover::BACKWARD);
  rig.hw.adc[2] = 90;  // and a cliff ahead: backing away is still allowed
  rig.run(100, 100);
  rig.host.command(id, CMD_BACKWARD, 0.1f);
  rig.run(30, 100);
  CHECK(rig.ack_result(id++) == ACK_TAKEN && rig.hw.speed1 == -2770);
  // The watchdog stops BACKWARD as any motion
  rig.run(WATCHDOG_MS + 50);
  CHECK(rig.rover.mode() == Rover::STOPPED && (rig.tele_flags() & F_WATCHDOG_STOP));
}

static void test_commands_run_once_and_never_late() {
  Rig rig;
  rig.connect();
  rig.run(1300, 100);  // the bias is known
  // A resend of a turn whose ACK was lost: acknowledged again, not turned twice
  rig.host.command(5, CMD_TURN_RIGHT, 20.0f);
  uint32_t waited = 0;
  do {
    rig.run(10, 100);
    waited += 10;
  } while (rig.rover.mode() != Rover::STOPPED && waited < 3000);
  CHECK_NEAR(rig.rover.heading_deg(), 20.0, HEADING_TOLERANCE_DEG + 0.01);
  size_t acks = rig.host.count(MSG_ACK);
  rig.host.command(5, CMD_TURN_RIGHT, 20.0f, 150);
  rig.run(30, 100);
  CHECK(rig.host.count(MSG_ACK) == acks + 1 && rig.ack_result(5) == ACK_TAKEN);
  CHECK(rig.rover.mode() == Rover::STOPPED);
  // A duplicate FORWARD after the rover stopped for an obstacle does not drive again
  rig.host.command(6, CMD_FORWARD);
  rig.run(30, 100);
  CHECK(rig.rover.mode() == Rover::FORWARD);
  rig.hw.adc[1] = 400;
  rig.run(150, 100);
  CHECK(rig.rover.mode() == Rover::STOPPED);
  rig.hw.adc[1] = 70;
  rig.run(150, 100);
  rig.host.command(6, CMD_FORWARD, 0, 100);
  rig.run(30, 100);
  CHECK(rig.ack_result(6) == ACK_TAKEN && rig.rover.mode() == Rover::STOPPED);
  // A refused command's duplicate gets the same answer
  rig.host.command(7, CMD_FORWARD, 5.0f);
  rig.host.command(7, CMD_FORWARD, 5.0f);
  rig.run(30, 100);
  CHECK(rig.host.count(MSG_ACK) == acks + 5 && rig.ack_result(7) == ACK_BAD_PARAMETER);
  // An id older than the newest is superseded, not run; STOP is always run
  rig.host.command(8, CMD_STOP);
  rig.host.command(6, CMD_FORWARD);
  rig.run(30, 100);
  CHECK(rig.ack_result(6) == ACK_SUPERSEDED && rig.rover.mode() == Rover::STOPPED);
  rig.host.command(9, CMD_FORWARD);
  rig.host.command(8, CMD_STOP);
  rig.run(30, 100);
  CHECK(rig.rover.mode() == Rover::STOPPED && rig.rover.last_command_id() == 8);
  // Issued longer ago than COMMAND_MAX_AGE_MS (the host's stamp): refused, not run late
  rig.host.command(10, CMD_FORWARD, 0, COMMAND_MAX_AGE_MS + 20);
  rig.run(30, 100);
  CHECK(rig.ack_result(10) == ACK_STALE && rig.rover.mode() == Rover::STOPPED);
  rig.host.command(11, CMD_FORWARD, 0, COMMAND_MAX_AGE_MS - 20);
  rig.run(30, 100);
  CHECK(rig.ack_result(11) == ACK_TAKEN && rig.rover.mode() == Rover::FORWARD);
  rig.host.command(12, CMD_STOP, 0, 5000);  // stopping late is still stopping
  rig.run(30, 100);
  CHECK(rig.ack_result(12) == ACK_TAKEN && rig.rover.mode() == Rover::STOPPED);
  // A line that held the frames back: the heartbeats and the command arrive late together
  rig.run(200);
  rig.host.hw.t -= 400;  // the host wrote these 400 ms ago
  rig.host.heartbeat();
  rig.host.command(13, CMD_FORWARD);
  rig.host.hw.t += 400;
  rig.run(30, 100);
  CHECK(rig.ack_result(13) == ACK_STALE && rig.rover.mode() == Rover::STOPPED);
  // A new session (HELLO) forgets the ids: the host's numbering may start again
  rig.host.hello();
  rig.run(30, 100);
  rig.host.command(1, CMD_FORWARD);
  rig.run(30, 100);
  CHECK(rig.ack_result(1) == ACK_TAKEN && rig.rover.mode() == Rover::FORWARD);
  // The rover's clock running faster than the host's is tolerated: the learnt lag lets go slowly.
  // 200 ppm for 2000 s puts the host 400 ms behind, more than COMMAND_MAX_AGE_MS.
  Rig drift;
  drift.connect();
  uint16_t taken = 0;
  for (uint16_t i = 1; i <= 20; i++) {
    for (int k = 0; k < 1000; k++) {
      drift.run(100);
      if (k % 50 == 0) drift.host.clock_offset--;
      drift.host.heartbeat();
    }
    drift.host.command(i, CMD_FORWARD);
    drift.run(20);
    taken += drift.ack_result(i) == ACK_TAKEN;
    drift.host.got.clear();
  }
  CHECK(taken == 20);
}

static void test_heading_fused_while_driving_straight() {
  // The gyro's bias moves by 8 digits (0.07 deg/s) after it was learnt, while driving straight:
  // the encoders hold the heading; turning, the gyro alone would have drifted 1.4 deg in 20 s.
  Rig rig;
  rig.connect();
  rig.run(1500, 100);
  rig.hw.gyro_bias = 20;
  rig.host.command(1, CMD_FORWARD);
  for (int i = 0; i < 40; i++) {  // 20 s
    rig.run(500, 100);
    rig.host.command((uint16_t)(2 + i), CMD_FORWARD);
  }
  CHECK(fabs(rig.rover.heading_deg() - rig.hw.true_deg) < 0.3);
  // A real yaw while driving (one side slips): seen by the gyro and by the encoders alike
  Rig yaw;
  yaw.hw.drive_yaw_dps = 0.5;
  yaw.connect();
  yaw.run(1500, 100);
  for (int i = 0; i < 20; i++) {  // 10 s: 5 deg of real yaw
    yaw.host.command((uint16_t)(1 + i), CMD_FORWARD);
    yaw.run(500, 100);
  }
  CHECK_NEAR(yaw.hw.true_deg, 5.0, 0.1);
  CHECK_NEAR(yaw.rover.heading_deg(), yaw.hw.true_deg, 0.3);
  // The pose follows the fused heading: x grows to the right as the heading turns clockwise
  CHECK(yaw.rover.odometry().x > 0.005);
  // Without the gyro, the heading is the encoders' alone while driving straight
  Rig nogyro(false);
  nogyro.hw.drive_yaw_dps = 0.5;
  nogyro.connect();
  for (int i = 0; i < 20; i++) {
    nogyro.host.command((uint16_t)(1 + i), CMD_FORWARD);
    nogyro.run(500, 100);
  }
  CHECK(nogyro.rover.heading_deg() > 2.0);
}

// Drive squares: FORWARD 2 s, turn 90 deg, n times, on a rover that yaws while driving and coasts
// after each turn, with a gyro bias that drifts. The error after n turns, deg.
static double heading_error_after_turns(int turns) {
  Rig rig;
  rig.hw.drive_yaw_dps = 0.3;
  rig.hw.coast_ms = 120;
  rig.connect();
  rig.run(1500, 100);
  uint16_t id = 1;
  float target = 0;
  for (int k = 0; k < turns; k++) {
    rig.hw.gyro_bias = (int16_t)(12 + (k % 3));  // a drift the still readings follow
    rig.host.command(id++, CMD_FORWARD);
    rig.run(1000, 100);
    rig.host.command(id++, CMD_FORWARD);
    rig.run(1000, 100);
    target = wrap_deg(target + 90.0f);
    rig.host.command(id++, CMD_TURN_RIGHT, target);
    uint32_t waited = 0;
    do {
      rig.run(10, 100);
      waited += 10;
    } while (rig.rover.mode() != Rover::STOPPED && waited < 5000);
    rig.run(600, 100);  // stand a moment: the coast ends, the bias is learnt on
  }
  return fabs(wrap_deg(rig.rover.heading_deg() - (float)rig.hw.true_deg));
}

static void test_heading_error_does_not_grow_with_turns() {
  double e4 = heading_error_after_turns(4), e16 = heading_error_after_turns(16);
  printf("heading error after 4 turns %.2f deg, after 16 turns %.2f deg\n", e4, e16);
  CHECK(e4 < 2.0 && e16 < 2.0);
}

static size_t claw_count(const Rig& rig, uint8_t command, size_t from = 0) {
  size_t n = 0;
  for (size_t i = from; i < rig.hw.claw_packets.size(); i++) n += rig.hw.claw_packets[i][1] == command;
  return n;
}
static uint16_t tele_battery(Rig& rig) {
  const Host::Msg* t = rig.host.last(MSG_TELEMETRY);
  return t ? get_u16(&t->body[39]) : 0xFFFF;
}

static void test_battery_voltage() {
  Rig rig;
  rig.connect();
  rig.run(1000, 100);
  CHECK(tele_battery(rig) == 124);  // 12.4 V, in tenths of a volt as the RoboClaw gives it
  CHECK(rig.rover.battery_dv() == 124);
  // Read at 2 Hz, as a request [address, 24] and its CRC-less form (a read sends no CRC)
  size_t from = rig.hw.claw_packets.size();
  rig.run(2000, 100);
  size_t reads = claw_count(rig, RC_READ_MAIN_BATTERY, from);
  CHECK(reads >= 4 && reads <= 5);
  for (size_t i = from; i < rig.hw.claw_packets.size(); i++)
    if (rig.hw.claw_packets[i][1] == RC_READ_MAIN_BATTERY) CHECK(rig.hw.claw_packets[i] == hex("80 18"));
  // ... beside the encoders, which keep their 25 Hz
  size_t enc = claw_count(rig, RC_READ_ENC_M1, from);
  CHECK(enc >= 48 && enc <= 51);
  // A new voltage is in the telemetry within one read period
  rig.hw.battery_dv = 148;
  rig.run(BATTERY_PERIOD_MS + 60, 100);
  CHECK(tele_battery(rig) == 148);
  // No answer, or a bad CRC: unknown (0), not the last value; the RoboClaw is not a fault for it
  rig.hw.battery_dv = -1;
  rig.run(BATTERY_PERIOD_MS + 60, 100);
  CHECK(tele_battery(rig) == 0 && !(rig.tele_flags() & F_ROBOCLAW_NO_ACK));
  rig.hw.battery_dv = 150;
  rig.run(BATTERY_PERIOD_MS + 60, 100);
  CHECK(tele_battery(rig) == 150);
  rig.hw.battery_corrupt = true;
  rig.run(BATTERY_PERIOD_MS + 60, 100);
  CHECK(tele_battery(rig) == 0);
  rig.hw.battery_corrupt = false;
  rig.run(BATTERY_PERIOD_MS + 60, 100);
  CHECK(tele_battery(rig) == 150);
  // Driving: still read, and the speeds still go out on time
  rig.host.command(1, CMD_FORWARD);
  from = rig.hw.claw_packets.size();
  rig.rover.poll();
  rig.run(1000, 100);
  CHECK(rig.hw.speed1 == FORWARD_SPEED && claw_count(rig, RC_READ_MAIN_BATTERY, from) >= 2);
  CHECK(claw_count(rig, RC_SPEED_M1M2, from) >= 5);
  // No RoboClaw at all: unknown
  Rig none(true, false);
  none.connect();
  none.run(1500, 100);
  CHECK(tele_battery(none) == 0 && (none.tele_flags() & F_ROBOCLAW_NO_ACK));
  none.hw.claw_present = true;
  none.run(1000, 100);
  CHECK(tele_battery(none) == 124);
}

static void test_gyro_bias_relearnt_after_motion() {
  // The bias is learnt at boot (12 digits); it moves to 20 while the rover drives. Standing
  // still afterwards the rest's readings weigh more the longer it stands.
  Rig rig;
  rig.connect();
  rig.run(3000, 100);
  CHECK(rig.rover.gyro_bias().n >= 60 && rig.rover.gyro_bias().known());
  CHECK_NEAR(rig.rover.gyro_bias().mean, 12.0, 1e-4);
  rig.host.command(1, CMD_FORWARD);
  rig.run(1000, 100);
  CHECK(rig.rover.gyro_bias().n == GYRO_BIAS_PRIOR);  // the old bias now counts as 1 s of rest
  CHECK_NEAR(rig.rover.gyro_bias().mean, 12.0, 1e-4);  // nothing learnt while moving
  rig.hw.gyro_bias = 20;
  rig.host.command(2, CMD_STOP);
  rig.run(GYRO_SETTLE_MS - 20, 100);
  CHECK(rig.rover.gyro_bias().n == GYRO_BIAS_PRIOR);  // not yet settled
  rig.run(2000, 100);
  const GyroBias& b = rig.rover.gyro_bias();
  int k = b.n - GYRO_BIAS_PRIOR;  // still readings of this rest
  CHECK(k >= 48 && k <= 51);      // one every 40 ms from GYRO_SETTLE_MS after the stop (1.98 s)
  CHECK_NEAR(b.mean, 12.0 + 8.0 * k / b.n, 1e-3);  // the plain mean of the prior and the rest
  CHECK(b.mean > 17.0);  // the former fixed 1/250 weight had moved it by 1.5 digits, to 13.5
  // Reported in mdps: round(mean x 8.75)
  const Host::Msg* t = rig.host.last(MSG_TELEMETRY);
  CHECK((int16_t)get_u16(&t->body[37]) == (int16_t)lroundf(b.mean * 8.75f));
}

int main() {
  test_crc_and_roboclaw_packets();
  test_frame_vectors();
  test_cobs_round_trip();
  test_odometry_and_glitch_filter();
  test_gyro_bias();
  test_ir_rangers();
  test_boot_telemetry_and_handshake();
  test_forward_watchdog_and_heartbeats();
  test_turn_to_heading();
  test_turn_overshoot_is_counted();
  test_turn_watchdog_and_stop_during_turn();
  test_gyro_missing();
  test_roboclaw_absent_and_corrupt();
  test_ir_stops_forward();
  test_bad_frames_gaps_and_new_session();
  test_forward_and_backward_speeds();
  test_commands_run_once_and_never_late();
  test_heading_fused_while_driving_straight();
  test_heading_error_does_not_grow_with_turns();
  test_battery_voltage();
  test_gyro_bias_relearnt_after_motion();
  printf("%d passed, %d failed\n", passed, failed);
  return failed ? 1 : 0;
}
