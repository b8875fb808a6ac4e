// AROA rover firmware for the BotArduino (ATmega328P, 16 MHz): the hardware layer.
//
// The logic (link, watchdog, turns, odometry, RoboClaw, IR stops) is plain C++ in rover.cpp and
// its modules, tested on the host; this file only binds it to the Arduino core. The host link
// is PROTOCOL.md. Builds with the Arduino IDE (board "Arduino Duemilanove", ATmega328P), with
// arduino-mk, or with firmware/Makefile.
#include <SoftwareSerial.h>
#include <Wire.h>
#include <avr/eeprom.h>
#ifdef AROA_AVR_WDT
#include <avr/wdt.h>
#endif
#include "config.h"
#include "rover.h"

// The reset cause, saved before the C runtime starts (MCUSR must be cleared early).
uint8_t reset_cause_at_boot __attribute__((section(".noinit")));
void save_reset_cause() __attribute__((naked, used, section(".init3")));
void save_reset_cause() {
  reset_cause_at_boot = MCUSR;
  MCUSR = 0;
#ifdef AROA_AVR_WDT
  wdt_disable();  // after a watchdog reset it is still running, at its shortest period
#endif
}

static SoftwareSerial claw_serial(ROBOCLAW_RX_PIN, ROBOCLAW_TX_PIN);

// L3GD20 registers
#define L3G_WHO_AM_I 0x0F
#define L3G_CTRL_REG1 0x20
#define L3G_CTRL_REG4 0x23
#define L3G_OUT_Z_L 0x2C
#define L3G_AUTO_INCREMENT 0x80

static bool l3g_write(uint8_t addr, uint8_t reg, uint8_t value) {
  Wire.beginTransmission(addr);
  Wire.write(reg);
  Wire.write(value);
  return Wire.endTransmission() == 0;
}

static bool l3g_read(uint8_t addr, uint8_t reg, uint8_t* out, uint8_t n) {
  Wire.beginTransmission(addr);
  Wire.write(reg);
  if (Wire.endTransmission(false) != 0) return false;
  if (Wire.requestFrom(addr, n) != n) return false;
  for (uint8_t i = 0; i < n; i++) out[i] = (uint8_t)Wire.read();
  return true;
}

class ArduinoHardware : public Hardware {
 public:
  uint32_t now_ms() override { return millis(); }
  int16_t host_read() override { return (int16_t)Serial.read(); }
  uint8_t host_room() override { return (uint8_t)Serial.availableForWrite(); }
  void host_write(const uint8_t* data, uint8_t n) override { Serial.write(data, n); }
  void claw_write(const uint8_t* data, uint8_t n) override { claw_serial.write(data, n); }
  int16_t claw_read() override { return (int16_t)claw_serial.read(); }

  bool gyro_init() override {
    static const uint8_t addresses[] = {0x6B, 0x6A};  // SA0 high, low
    for (uint8_t i = 0; i < 2; i++) {
      uint8_t who = 0;
      if (!l3g_read(addresses[i], L3G_WHO_AM_I, &who, 1)) continue;
      if (who != 0xD4 && who != 0xD7) continue;  // L3GD20, L3GD20H
      gyro_ = addresses[i];
      // Normal mode, x y z on, 95 Hz; +-250 dps (0.00875 dps/digit)
      return l3g_write(gyro_, L3G_CTRL_REG1, 0x0F) && l3g_write(gyro_, L3G_CTRL_REG4, 0x00);
    }
    gyro_ = 0;
    return false;
  }

  bool gyro_read_z(int16_t& z) override {
    uint8_t b[2];
    if (!gyro_ || !l3g_read(gyro_, L3G_OUT_Z_L | L3G_AUTO_INCREMENT, b, 2)) return false;
    z = (int16_t)(b[0] | ((uint16_t)b[1] << 8));
    return true;
  }

  uint16_t ir_adc(uint8_t i) override { return (uint16_t)analogRead(A0 + i); }

 private:
  uint8_t gyro_ = 0;
};

static ArduinoHardware hardware;
static Rover rover(hardware);

void setup() {
  // A boot counter in EEPROM: the host tells a firmware reset from a glitch by it.
  uint16_t boot_id = (uint16_t)(eeprom_read_word((uint16_t*)0) + 1);
  eeprom_update_word((uint16_t*)0, boot_id);

  Serial.begin(HOST_BAUD);
  claw_serial.begin(ROBOCLAW_BAUD);
  Wire.begin();
  Wire.setClock(400000);
  Wire.setWireTimeout(3000, true);  // a stuck bus costs 3 ms, never a hang
  rover.begin(boot_id, reset_cause_at_boot);
#ifdef AROA_AVR_WDT
  // Only with a bootloader that survives a watchdog reset (Optiboot): the Duemilanove's old one
  // loops after it. make AVR_WDT=1 (README).
  wdt_enable(WDTO_250MS);
#endif
}

void loop() {
  rover.poll();
#ifdef AROA_AVR_WDT
  wdt_reset();
#endif
}
