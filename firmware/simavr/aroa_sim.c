/*
 * aroa_sim: the rover firmware in a simulated ATmega328P (simavr), with the parts it talks to.
 *
 *   aroa_sim FIRMWARE.elf [--no-roboclaw] [--no-gyro] [--fast]
 *
 * UART0 is bridged to a pty by simavr's uart_pty; the first stdout line is "PTY <path>", the
 * port the host driver opens. The simulation is paced to real time (--fast: as fast as it runs),
 * because the firmware's watchdog and the host's heartbeats are both timed in real time; it may
 * fall behind on a busy machine but never runs faster than real time to catch up.
 *
 * The parts, played here:
 *   - 4 GP2D12 rangers on ADC0..3: nothing ahead (0.34 V), floor 12 cm below (2.05 V);
 *   - an L3GD20 gyro on TWI at 0x6B whose z rate follows the motors (45 deg/s clockwise when the
 *     right side backs and the left drives at the turn speed), or none (--no-gyro);
 *   - a RoboClaw on the SoftwareSerial pins (D13 -> its S1, D12 <- its S2, 38400 baud): it checks
 *     each packet's CRC, acknowledges writes with 0xFF, keeps the commanded speeds and integrates
 *     them into encoder counts it returns to ReadEncM1/M2, answers ReadMainBatteryVoltage (24)
 *     with its battery (12.4 V unless told), and stops both motors when no valid
 *     packet has come for its serial timeout (command 14, 100 ms units; 0 = never), as the real
 *     one does; or none (--no-roboclaw).
 *
 * Commands on stdin, one per line: "reset" (an external reset of the AVR), "hang" (the AVR's main
 * program is stuck in an endless loop from now on, its interrupts still running, as a firmware
 * bug would leave it), "ir I MILLIVOLTS", "battery DECIVOLTS" (the main battery the RoboClaw
 * reads; -1: it does not answer command 24), "gyro_bias DIGITS" (the gyro's z reading at rest),
 * "quit". State lines go to stdout: "SPEED m1 m2" whenever
 * the RoboClaw's speeds change, "SERIAL_TIMEOUT n" when told its packet timeout, "TIMEOUT_STOP ms"
 * when that timeout stops the motors, "HANG ms" and "RESET" when done (ms: simulated time). A firmware built with
 * make AVR_WDT=1 restarts by the AVR's own watchdog (simavr's) after a hang, and says so in its
 * HELLO_ACK's reset cause.
 */
#include <fcntl.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "avr_adc.h"
#include "avr_ioport.h"
#include "avr_twi.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"
#include "sim_time.h"
#include "parts/uart_pty.h"

#define F_CPU 16000000UL
#define CLAW_BAUD 38400UL
#define BIT_CYCLES ((double)F_CPU / CLAW_BAUD)

static avr_t* avr;
static uart_pty_t uart;
static int have_claw = 1, have_gyro = 1;

/* ---- RoboClaw ------------------------------------------------------------------------------ */

static uint16_t crc16(const uint8_t* d, int n, uint16_t crc) {
  for (int i = 0; i < n; i++) {
    crc ^= (uint16_t)d[i] << 8;
    for (int b = 0; b < 8; b++) crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
  }
  return crc;
}

static struct {
  /* receiver on the firmware's TX pin (D13 = PB5) */
  int level;                 /* line level, idle high */
  int receiving;
  avr_cycle_count_t start;   /* cycle of the start bit's falling edge */
  avr_cycle_count_t last_edge;
  uint8_t shift;
  int next_bit;              /* next data bit to sample, 0..7; 8 = stop */
  uint8_t packet[32];
  int len;
  /* transmitter to the firmware's RX pin (D12 = PB4) */
  avr_irq_t* rx_pin;
  uint8_t out[16];
  int out_len, out_pos, out_bit;
  /* the motors */
  int32_t speed1, speed2;
  double enc1, enc2;
  avr_cycle_count_t last_motion;
  avr_cycle_count_t last_byte;
  avr_cycle_count_t last_packet; /* the last valid packet addressed to it */
  int timeout_ds;                /* its serial timeout, 100 ms units; 0: none */
  int battery_dv;                /* main battery, tenths of a volt; < 0: no answer to command 24 */
} claw = {.battery_dv = 124};



static void motion_update(void) {
  double dt = (double)(avr->cycle - claw.last_motion) / F_CPU;
  claw.enc1 += claw.speed1 * dt;
  claw.enc2 += claw.speed2 * dt;
  claw.last_motion = avr->cycle;
}

static void claw_set_speeds(int32_t s1, int32_t s2) {
  motion_update();
  if (s1 != claw.speed1 || s2 != claw.speed2) {
    printf("SPEED %d %d\n", s1, s2);
    fflush(stdout);
  }
  claw.speed1 = s1;
  claw.speed2 = s2;
}

/* The RoboClaw's own safety: no valid packet for its timeout, motors off. */
static void claw_check_timeout(void) {
  if (!claw.timeout_ds || (!claw.speed1 && !claw.speed2)) return;
  if (avr->cycle - claw.last_packet < (avr_cycle_count_t)claw.timeout_ds * (F_CPU / 10)) return;
  claw_set_speeds(0, 0);
  printf("TIMEOUT_STOP %llu\n", (unsigned long long)(avr->cycle / (F_CPU / 1000)));
  fflush(stdout);
}

static avr_cycle_count_t claw_tx_bit(avr_t* a, avr_cycle_count_t when, void* param) {
  (void)param;
  /* frame: start (0), 8 data bits LSB first, stop (1) */
  int bit = claw.out_bit;
  uint8_t byte = claw.out[claw.out_pos];
  int level = bit == 0 ? 0 : bit <= 8 ? (byte >> (bit - 1)) & 1 : 1;
  avr_raise_irq(claw.rx_pin, level);
  if (++claw.out_bit > 9) {
    claw.out_bit = 0;
    if (++claw.out_pos >= claw.out_len) {
      claw.out_len = claw.out_pos = 0;
      return 0;
    }
  }
  (void)a;
  return when + (avr_cycle_count_t)BIT_CYCLES;
}

static void claw_reply(const uint8_t* d, int n) {
  memcpy(claw.out, d, n);
  claw.out_len = n;
  claw.out_pos = claw.out_bit = 0;
  /* the RoboClaw answers after about 100 us */
  avr_cycle_timer_register(avr, F_CPU / 10000, claw_tx_bit, NULL);
}

static uint32_t be32(const uint8_t* p) { return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3]; }

/* Is the packet so far complete? Then act on it. Returns 1 if it was consumed. */
static int claw_packet(void) {
  uint8_t* p = claw.packet;
  if (claw.len < 2) return 0;
  if (p[0] != 0x80) return 1; /* not our address: drop */
  int need;
  switch (p[1]) {
    case 16: case 17: case 24: need = 2; break;
    case 14: need = 5; break;
    case 20: need = 4; break;
    case 35: case 36: need = 8; break;
    case 37: need = 12; break;
    case 28: case 29: need = 20; break;
    default: return 1;
  }
  if (claw.len < need) return 0;
  if (p[1] == 16 || p[1] == 17) {
    claw.last_packet = avr->cycle;
    motion_update();
    uint8_t r[7];
    uint32_t v = (uint32_t)(int32_t)(p[1] == 16 ? claw.enc1 : claw.enc2);
    r[0] = v >> 24; r[1] = v >> 16; r[2] = v >> 8; r[3] = v; r[4] = 0;
    uint16_t c = crc16(r, 5, crc16(p, 2, 0));
    r[5] = c >> 8; r[6] = c;
    claw_reply(r, 7);
    return 1;
  }
  if (p[1] == 24) {
    if (claw.battery_dv < 0) return 1;
    uint8_t r[4] = {(uint8_t)(claw.battery_dv >> 8), (uint8_t)claw.battery_dv, 0, 0};
    uint16_t c = crc16(r, 2, crc16(p, 2, 0));
    r[2] = c >> 8; r[3] = c;
    claw_reply(r, 4);
    return 1;
  }
  uint16_t c = crc16(p, need - 2, 0);
  if (((uint16_t)p[need - 2] << 8 | p[need - 1]) != c) return 1; /* bad CRC: silence */
  claw.last_packet = avr->cycle;
  if (p[1] == 37 || p[1] == 35 || p[1] == 36) {
    int32_t s1 = claw.speed1, s2 = claw.speed2;
    if (p[1] == 37) { s1 = (int32_t)be32(p + 2); s2 = (int32_t)be32(p + 6); }
    else if (p[1] == 35) s1 = (int32_t)be32(p + 2);
    else s2 = (int32_t)be32(p + 2);
    claw_set_speeds(s1, s2);
  } else if (p[1] == 14) {
    claw.timeout_ds = p[2];
    printf("SERIAL_TIMEOUT %d\n", p[2]); /* 100 ms units */
    fflush(stdout);
  } else if (p[1] == 20) {
    motion_update();
    claw.enc1 = claw.enc2 = 0;
  }
  uint8_t ack = 0xFF;
  claw_reply(&ack, 1);
  return 1;
}

static void claw_byte(uint8_t b) {
  /* a pause of more than 5 ms starts a new packet, as the RoboClaw's own timeout does */
  if (avr->cycle - claw.last_byte > F_CPU / 200) claw.len = 0;
  claw.last_byte = avr->cycle;
  if (claw.len < (int)sizeof claw.packet) claw.packet[claw.len++] = b;
  if (claw_packet()) claw.len = 0;
}

/* Sample the data bits that fall between the last edge and `until`, at the line level held. */
static void claw_rx_advance(avr_cycle_count_t until) {
  while (claw.receiving) {
    avr_cycle_count_t at = claw.start + (avr_cycle_count_t)((1.5 + claw.next_bit) * BIT_CYCLES);
    if (at > until) return;
    if (claw.next_bit < 8) {
      if (claw.level) claw.shift |= (uint8_t)(1 << claw.next_bit);
      claw.next_bit++;
    } else {
      claw.receiving = 0;
      if (claw.level) claw_byte(claw.shift); /* a low stop bit is a framing error */
    }
  }
}

static avr_cycle_count_t claw_rx_flush(avr_t* a, avr_cycle_count_t when, void* param) {
  (void)a; (void)param;
  claw_rx_advance(when);
  return 0;
}

static void claw_tx_pin(avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq; (void)param;
  if (!have_claw) return;
  int level = value ? 1 : 0;
  claw_rx_advance(avr->cycle);
  if (level == claw.level) return;
  claw.level = level;
  if (!claw.receiving && level == 0) {
    claw.receiving = 1;
    claw.start = avr->cycle;
    claw.shift = 0;
    claw.next_bit = 0;
    avr_cycle_timer_register(avr, (avr_cycle_count_t)(10 * BIT_CYCLES), claw_rx_flush, NULL);
  }
}

/* ---- L3GD20 on TWI ------------------------------------------------------------------------ */

static struct {
  avr_irq_t* irq;
  uint8_t selected, reg, index;
  uint8_t regs[0x40];
} gyro;

static int gyro_bias_digits = 3;

static int16_t gyro_rate_digits(void) {
  /* clockwise (GYRO_SIGN +1) when M1 (right) backs and M2 (left) drives */
  double turn = (claw.speed2 - claw.speed1) / 2.0 / 2500.0;
  double dps = 45.0 * turn;
  return (int16_t)((int)(dps / 0.00875 / 1.01) + gyro_bias_digits); /* plus a bias the firmware learns */
}

static void gyro_twi(avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq; (void)param;
  avr_twi_msg_irq_t v;
  v.u.v = value;
  if (v.u.twi.msg & TWI_COND_STOP) gyro.selected = 0;
  if (v.u.twi.msg & TWI_COND_START) {
    gyro.selected = 0;
    gyro.index = 0;
    if ((v.u.twi.addr & 0xFE) == (0x6B << 1)) {
      gyro.selected = v.u.twi.addr;
      avr_raise_irq(gyro.irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, gyro.selected, 1));
    }
  }
  if (!gyro.selected) return;
  if (v.u.twi.msg & TWI_COND_WRITE) {
    avr_raise_irq(gyro.irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, gyro.selected, 1));
    if (gyro.index++ == 0) gyro.reg = v.u.twi.data & 0x7F;
    else gyro.regs[gyro.reg++ & 0x3F] = v.u.twi.data;
  }
  if (v.u.twi.msg & TWI_COND_READ) {
    int16_t z = gyro_rate_digits();
    gyro.regs[0x2C] = (uint8_t)z;
    gyro.regs[0x2D] = (uint8_t)((uint16_t)z >> 8);
    uint8_t data = gyro.regs[gyro.reg & 0x3F];
    gyro.reg++;
    avr_raise_irq(gyro.irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_READ, gyro.selected, data));
  }
}

static void gyro_attach(void) {
  static const char* names[2] = {"8>gyro.in", "32<gyro.out"};
  gyro.irq = avr_alloc_irq(&avr->irq_pool, 0, 2, names);
  gyro.regs[0x0F] = 0xD4; /* WHO_AM_I of the L3GD20 */
  avr_irq_register_notify(gyro.irq + TWI_IRQ_OUTPUT, gyro_twi, NULL);
  avr_connect_irq(gyro.irq + TWI_IRQ_INPUT, avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT));
  avr_connect_irq(avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT), gyro.irq + TWI_IRQ_OUTPUT);
}

/* ---- IR rangers ------------------------------------------------------------------------------ */

static uint32_t ir_mv[4] = {340, 340, 2050, 2050};

static void ir_apply(void) {
  for (int i = 0; i < 4; i++) avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + i), ir_mv[i]);
}

/* ---- main ----------------------------------------------------------------------------------- */

static double wall(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static int handle_stdin(void) {
  static char line[128];
  static size_t len;
  char c;
  while (read(0, &c, 1) == 1) {
    if (c != '\n') {
      if (len < sizeof line - 1) line[len++] = c;
      continue;
    }
    line[len] = 0;
    len = 0;
    if (!strcmp(line, "quit")) return 1;
    if (!strcmp(line, "hang")) {
      /* rjmp .-2 in the unused top of the flash, and the program counter sent there */
      uint32_t at = (avr->flashend - 1) & ~1u;
      avr->flash[at] = 0xFF;
      avr->flash[at + 1] = 0xCF;
      avr->pc = at;
      printf("HANG %llu\n", (unsigned long long)(avr->cycle / (F_CPU / 1000)));
      fflush(stdout);
    }
    if (!strcmp(line, "reset")) {
      avr_reset(avr);
      ir_apply();
      avr_raise_irq(claw.rx_pin, 1);
      printf("RESET\n");
      fflush(stdout);
    }
    int i;
    unsigned mv;
    if (sscanf(line, "ir %d %u", &i, &mv) == 2 && i >= 0 && i < 4) {
      ir_mv[i] = mv;
      ir_apply();
    }
    if (sscanf(line, "battery %d", &i) == 1) claw.battery_dv = i;
    if (sscanf(line, "gyro_bias %d", &i) == 1) gyro_bias_digits = i;
  }
  return 0;
}

int main(int argc, char** argv) {
  const char* elf = NULL;
  int fast = 0;
  for (int i = 1; i < argc; i++) {
    if (!strcmp(argv[i], "--no-roboclaw")) have_claw = 0;
    else if (!strcmp(argv[i], "--no-gyro")) have_gyro = 0;
    else if (!strcmp(argv[i], "--fast")) fast = 1;
    else elf = argv[i];
  }
  if (!elf) {
    fprintf(stderr, "usage: %s FIRMWARE.elf [--no-roboclaw] [--no-gyro] [--fast]\n", argv[0]);
    return 2;
  }
  elf_firmware_t fw;
  memset(&fw, 0, sizeof fw);
  if (elf_read_firmware(elf, &fw) != 0) {
    fprintf(stderr, "aroa_sim: cannot read firmware %s\n", elf);
    return 1;
  }
  avr = avr_make_mcu_by_name("atmega328p");
  if (!avr) {
    fprintf(stderr, "aroa_sim: simavr has no atmega328p\n");
    return 1;
  }
  avr_init(avr);
  fw.frequency = F_CPU;
  avr_load_firmware(avr, &fw);
  avr->frequency = F_CPU;
  avr->vcc = avr->avcc = avr->aref = 5000;

  uart_pty_init(avr, &uart);
  uart_pty_connect(&uart, '0');
  fcntl(0, F_SETFL, fcntl(0, F_GETFL) | O_NONBLOCK);

  claw.level = 1;
  claw.rx_pin = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), IOPORT_IRQ_PIN4);
  avr_raise_irq(claw.rx_pin, 1); /* idle line */
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), IOPORT_IRQ_PIN5), claw_tx_pin, NULL);
  if (have_gyro) gyro_attach();
  ir_apply();

  printf("PTY %s\n", uart.pty.slavename);
  fflush(stdout);

  double t0 = wall();
  avr_cycle_count_t next_check = 0;
  for (;;) {
    int state = avr_run(avr);
    if (state == cpu_Done || state == cpu_Crashed) {
      fprintf(stderr, "aroa_sim: the AVR stopped (state %d)\n", state);
      break;
    }
    if (avr->cycle >= next_check) {
      next_check = avr->cycle + F_CPU / 1000; /* every simulated ms */
      if (have_claw) claw_check_timeout();
      if (handle_stdin()) break;
      if (!fast) {
        double sim_s = (double)avr->cycle / F_CPU, ahead = sim_s - (wall() - t0);
        if (ahead > 0.002) usleep((useconds_t)(ahead * 1e6));
        /* Behind (the machine is busy): the time lost is forgiven, never caught up by running
         * faster than real time, as the AVR's crystal never does. */
        else if (ahead < -0.005) t0 = wall() - sim_s;
      }
    }
  }
  uart_pty_stop(&uart);
  return 0;
}
