/* uno_sim: an Arduino UNO (ATmega328P, 16 MHz) in simavr, for testing the firmware without a
 * board. UART0 is bridged to a pseudo-terminal on our own IRQ callbacks (simavr's uart_pty
 * part stalls after a few hundred unanswered bytes), and every edge of the STEP, DIR and
 * ENABLE pins is logged with its cycle count.
 *
 *   uno_sim FIRMWARE.elf PIN_LOG [--speed X] [--start AXIS:STEPS]... [--endstop AXIS:PIN:TRIP:SIDE]...
 *           [--bootloader OPTIBOOT.hex] [--faults SEED:RATE] [--stall INDEX:MS]
 *           [--estop-at AXIS:STEPS:NTH] [--glitch AXIS:STEPS:NTH:US]
 *
 * Prints "PTY <path>" on a line of stdout, then runs until SIGTERM or SIGINT, or until 2 s of
 * simulated time after its parent died (a host killed with SIGKILL): the board goes on as a
 * real one would, the log shows what it did, and nothing is left orphaned.
 * SIGUSR1 resets the MCU (a firmware reset mid-run); SIGUSR2 toggles the e-stop button on D2
 * (pressed: high, as a normally-closed button to GND with the pull-up reads). The simulation
 * is paced to the wall clock, so that host time-outs mean what they mean; --speed X runs
 * simulated time X times as fast (for tests where the host's timing is not what is tested).
 *
 * The simulated arm: each axis' physical position [steps] starts at --start (0) and follows
 * the STEP pulses and the DIR level; it does not change on a reset. An endstop switch on
 * Arduino pin PIN (9-12, 14-19) trips (reads high) while the position is <= TRIP (SIDE -1) or
 * >= TRIP (SIDE 1), otherwise it reads low (closed).
 *
 * The pin log is a sequence of 10-byte little-endian records: cycle u64, pin u8, level u8.
 * Pins 4-7 are PORTD 4-7 (STEP0, DIR0, STEP1, DIR1), 8 is PORTB 0 (ENABLE, active low),
 * 2 the e-stop input and 9-19 the endstop inputs as driven by the simulator; pin 254 is a byte
 * handed to the UART receiver (level: the byte), 253 the moment the parent was found gone,
 * 255 a reset.
 *
 * The line's faults, all on a fixed schedule, the same for every run whatever the host's
 * timing or how its writes are chunked:
 * --faults SEED:RATE: each byte in either direction is faulted with probability RATE
 *   (corrupted: one bit flipped; dropped; duplicated: the three equally likely), decided by a
 *   hash of SEED, the direction and the byte's index in that direction alone (hw/faults.py
 *   computes the same schedule). At exit a line "FAULTS sent S corrupt C drop D dup U" per
 *   direction (host, board) goes to stderr.
 * --stall INDEX:MS: from the host's byte INDEX on, the line carries nothing for MS ms of
 *   simulated time (the bytes wait, none is lost); pin 252 on the log marks the stall's start
 *   (level 1) and end (0).
 * --estop-at AXIS:STEPS:NTH: the e-stop button is pressed when a step brings the axis'
 *   physical position to STEPS for the NTH time (1: the first).
 * --glitch AXIS:STEPS:NTH:US: when a step brings the axis to STEPS for the NTH time, its
 *   switch reads triggered for US microseconds (a noisy sample), then as before.
 * A reset by the MCU's own watchdog is logged as pin 255 with level 1 (outside boot mode); the
 * log's cycle count goes on across every reset.
 *
 * --bootloader: the board as shipped, Optiboot in its boot section (optiboot.c beside this file), and
 * the DTR reset: each time a program opens the pty the MCU gets an external reset, as an UNO
 * does when its port is opened. FIRMWARE may then be "-", a board with no sketch yet. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <pty.h>
#include <sys/inotify.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <avr_extint.h>
#include <avr_ioport.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_cycle_timers.h>
#include <sim_elf.h>
#include <sim_irq.h>

#include "optiboot.h"

#define F_CPU 16000000UL
#define POLL_CYCLES 800 /* 50 us of simulated time between pty polls */

static volatile sig_atomic_t stop_requested, reset_requested, estop_toggles, where_requested;
static FILE *pin_log;
static avr_t *avr;
static int pty_master = -1;
static int uart_xon = 1;
static int boot_mode, port_open; /* --bootloader; a program holds the pty's other end */
static unsigned long tx_dropped;
static uint64_t cycle_base; /* cycles of the runs before the last reset: the log's clock goes on */
static int own_reset;       /* a reset of ours (a signal, a DTR reset) was just made */

/* The fault schedule (--faults): one decision per direction and byte index. */
static uint64_t fault_seed;
static double fault_rate;
static uint64_t sent[2];                 /* bytes offered, per direction (0: host, 1: board) */
static unsigned long fault_counts[2][3]; /* corrupt, drop, dup */
enum { F_NONE = -1, F_CORRUPT = 0, F_DROP = 1, F_DUP = 2 };

static uint64_t splitmix64(uint64_t x)
{
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

/* The fault for byte `index` of direction `dir`, and in *bit the bit a corruption flips. */
static int fault_for(int dir, uint64_t index, int *bit)
{
    if (fault_rate <= 0)
        return F_NONE;
    uint64_t h = splitmix64(fault_seed ^ splitmix64(((uint64_t)dir << 62) ^ index));
    double u = (double)(h >> 11) * (1.0 / 9007199254740992.0); /* [0, 1) from 53 bits */
    if (u >= fault_rate)
        return F_NONE;
    *bit = (int)(h & 7);
    return (int)((h >> 3) % 3);
}

/* Apply the schedule to one byte of direction `dir`: the bytes to pass on into out[0..],
 * 0 to 2 of them. */
static int apply_faults(int dir, uint8_t b, uint8_t out[2])
{
    int bit = 0, f = fault_for(dir, sent[dir]++, &bit);
    if (f != F_NONE)
        fault_counts[dir][f]++;
    switch (f) {
    case F_DROP:
        return 0;
    case F_CORRUPT:
        out[0] = (uint8_t)(b ^ (1u << bit));
        return 1;
    case F_DUP:
        out[0] = out[1] = b;
        return 2;
    default:
        out[0] = b;
        return 1;
    }
}

static int64_t stall_index = -1; /* --stall */
static uint64_t stall_cycles, stall_until;
static int stalling;
static int estop_axis = -1, glitch_axis = -1; /* --estop-at, --glitch */
static int64_t estop_steps, glitch_steps;
static int estop_nth, glitch_nth; /* reaches of the position still to come, this one included */
static uint32_t glitch_us;
static int glitching = -1;
static int estop_level; /* the e-stop input as driven: 1 pressed */

static void on_signal(int sig)
{
    if (sig == SIGUSR1)
        reset_requested = 1;
    else if (sig == SIGUSR2)
        estop_toggles++;
    else if (sig == SIGQUIT)
        where_requested = 1;
    else
        stop_requested = 1;
}

static void log_edge(uint8_t pin, uint8_t level)
{
    uint8_t rec[10];
    uint64_t c = cycle_base + avr->cycle;
    for (int i = 0; i < 8; i++)
        rec[i] = (uint8_t)(c >> (8 * i));
    rec[8] = pin;
    rec[9] = level;
    fwrite(rec, sizeof rec, 1, pin_log);
}

#define MAX_ENDSTOPS 2
static int64_t phys[2];
static uint8_t dir_level[2];
static struct {
    int axis, pin, side, level;
    int64_t trip;
    avr_irq_t *irq;
} endstops[MAX_ENDSTOPS];
static int n_endstops;

static avr_irq_t *input_irq(int pin)
{
    if (pin == 2)
        return avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2);
    if (pin >= 9 && pin <= 12)
        return avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), pin - 8);
    if (pin >= 14 && pin <= 19)
        return avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), pin - 14);
    return NULL;
}

/* Drive an input from outside. The level is also made the port's "external" default, or
 * simavr would replace it with the pull-up's level whenever the firmware writes the port. */
static void drive_input(avr_irq_t *irq, int pin, int level)
{
    static uint8_t ext_mask[3], ext_value[3];
    char port = pin == 2 ? 'D' : pin <= 12 ? 'B' : 'C';
    int bit = pin == 2 ? 2 : pin <= 12 ? pin - 8 : pin - 14;
    int k = port - 'B';
    ext_mask[k] |= (uint8_t)(1u << bit);
    if (level)
        ext_value[k] |= (uint8_t)(1u << bit);
    else
        ext_value[k] &= (uint8_t)~(1u << bit);
    avr_ioport_external_t ext = {.name = (unsigned long)port, .mask = ext_mask[k],
                                 .value = ext_value[k]};
    avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL(port), &ext);
    log_edge((uint8_t)pin, (uint8_t)level);
    avr_raise_irq(irq, (uint32_t)level);
}

static void update_endstops(int force)
{
    for (int i = 0; i < n_endstops; i++) {
        int64_t p = phys[endstops[i].axis];
        int level = endstops[i].side < 0 ? p <= endstops[i].trip : p >= endstops[i].trip;
        if (endstops[i].axis == glitching)
            level = 1;
        if (force || level != endstops[i].level) {
            endstops[i].level = level;
            drive_input(endstops[i].irq, endstops[i].pin, level);
        }
    }
}

static avr_cycle_count_t glitch_end(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)a;
    (void)when;
    (void)param;
    glitching = -1;
    update_endstops(0);
    return 0;
}

static void on_pin(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    uint8_t pin = (uint8_t)(uintptr_t)param, level = (uint8_t)(value & 1);
    log_edge(pin, level);
    if (pin == 5 || pin == 7) {
        dir_level[(pin - 5) / 2] = level;
    } else if ((pin == 4 || pin == 6) && level) {
        int a = (pin - 4) / 2;
        phys[a] += dir_level[a] ? -1 : 1;
        if (a == glitch_axis && phys[a] == glitch_steps && --glitch_nth == 0) {
            glitch_axis = -1; /* once */
            glitching = a;
            avr_cycle_timer_register_usec(avr, glitch_us, glitch_end, NULL);
        }
        update_endstops(0);
        if (a == estop_axis && phys[a] == estop_steps && --estop_nth == 0) {
            estop_axis = -1;
            if (!estop_level) { /* pressed at once, in the same cycle as that step */
                estop_level = 1;
                drive_input(input_irq(2), 2, 1);
            }
        }
    }
}

static void on_uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    uint8_t b = (uint8_t)value;
    if (boot_mode && !port_open)
        return; /* nobody listening: an UNO's bytes are lost on the USB bridge */
    /* A real UART sends whether or not the host reads: a host that does not keep up loses
     * bytes in its driver's buffer. Waiting here instead could deadlock a host blocked on
     * writing to us. */
    uint8_t out[2];
    int n = apply_faults(1, b, out);
    for (int i = 0; i < n; i++)
        if (write(pty_master, &out[i], 1) < 0 && errno == EAGAIN)
            tx_dropped++;
}

static void on_xon(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    (void)param;
    uart_xon = 1;
}

static void on_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    (void)param;
    uart_xon = 0;
}

static double wall_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

struct options {
    const char *firmware; /* an ELF, or "-" in boot mode: a board with no sketch yet */
    const char *pin_log;
    const char *bootloader; /* --bootloader: Optiboot's hex, or NULL */
    double speed;           /* --speed: simulated seconds per wall-clock second */
};

/* What the main loop keeps from one poll of the host to the next. */
struct loop {
    double speed;
    avr_irq_t *uart_in, *estop_irq;
    pid_t parent;
    uint64_t parent_gone_at; /* the cycle the parent was found gone, 0 while it lives */
    int opens_fd, opens;     /* boot mode: inotify's record of the pty's opens, and a count */
    uint8_t inbuf[4096];     /* bytes from the host not yet handed to the UART */
    size_t in_len, in_pos;
    double t0; /* the wall clock and the cycle count the pacing counts from */
    uint64_t cycle0, next_poll, last_cycle;
    uint64_t flushed_slot; /* the 20 ms slot of simulated time the pin log was last flushed in */
    avr_flashaddr_t last_pc;
};

static int usage(const char *program)
{
    fprintf(stderr,
            "usage: %s FIRMWARE.elf PIN_LOG [--speed X] [--start AXIS:STEPS]... "
            "[--endstop AXIS:PIN:TRIP:SIDE]... [--bootloader HEX]\n",
            program);
    return 2;
}

/* The command line into `o`, the simulated arm's start and its switches; 0, or the exit
 * status of a bad command line. */
static int parse_args(int argc, char **argv, struct options *o)
{
    if (argc < 3)
        return usage(argv[0]);
    memset(o, 0, sizeof *o);
    o->speed = 1.0;
    o->firmware = argv[1];
    o->pin_log = argv[2];
    for (int i = 3; i < argc; i++) {
        int axis, pin, side;
        long long v;
        if (strcmp(argv[i], "--speed") == 0 && i + 1 < argc &&
            sscanf(argv[i + 1], "%lf", &o->speed) == 1 && o->speed > 0 && o->speed <= 100) {
            i++;
        } else if (strcmp(argv[i], "--bootloader") == 0 && i + 1 < argc) {
            o->bootloader = argv[++i];
        } else if (strcmp(argv[i], "--faults") == 0 && i + 1 < argc &&
                   sscanf(argv[i + 1], "%llu:%lf", (unsigned long long *)&fault_seed,
                          &fault_rate) == 2 &&
                   fault_rate >= 0 && fault_rate <= 1) {
            i++;
        } else if (strcmp(argv[i], "--stall") == 0 && i + 1 < argc &&
                   sscanf(argv[i + 1], "%lld:%lld", (long long *)&stall_index, &v) == 2 &&
                   stall_index >= 0 && v > 0) {
            stall_cycles = (uint64_t)v * (F_CPU / 1000);
            i++;
        } else if (strcmp(argv[i], "--estop-at") == 0 && i + 1 < argc &&
                   sscanf(argv[i + 1], "%d:%lld:%d", &axis, &v, &estop_nth) == 3 &&
                   axis >= 0 && axis < 2 && estop_nth > 0) {
            estop_axis = axis;
            estop_steps = v;
            i++;
        } else if (strcmp(argv[i], "--glitch") == 0 && i + 1 < argc &&
                   sscanf(argv[i + 1], "%d:%lld:%d:%d", &axis, &v, &glitch_nth, &pin) == 4 &&
                   axis >= 0 && axis < 2 && glitch_nth > 0 && pin > 0) {
            glitch_axis = axis;
            glitch_steps = v;
            glitch_us = (uint32_t)pin;
            i++;
        } else if (strcmp(argv[i], "--start") == 0 && i + 1 < argc &&
                   sscanf(argv[i + 1], "%d:%lld", &axis, &v) == 2 && axis >= 0 && axis < 2) {
            phys[axis] = v;
            i++;
        } else if (strcmp(argv[i], "--endstop") == 0 && i + 1 < argc &&
                   n_endstops < MAX_ENDSTOPS &&
                   sscanf(argv[i + 1], "%d:%d:%lld:%d", &axis, &pin, &v, &side) == 4 &&
                   axis >= 0 && axis < 2 && (side == 1 || side == -1) &&
                   ((pin >= 9 && pin <= 12) || (pin >= 14 && pin <= 19))) {
            endstops[n_endstops].axis = axis;
            endstops[n_endstops].pin = pin;
            endstops[n_endstops].trip = v;
            endstops[n_endstops].side = side;
            n_endstops++;
            i++;
        } else {
            fprintf(stderr, "uno_sim: bad argument %s\n", argv[i]);
            return 2;
        }
    }
    boot_mode = o->bootloader != NULL;
    return 0;
}

/* The ATmega328P at 16 MHz with the firmware in its flash and, in boot mode, Optiboot in
 * its boot section; 0, or 1 with a message on stderr. */
/* simavr's own handling of a sleeping MCU waits out the skipped cycles in wall time; the
 * pacing below does that already. */
static void no_wall_sleep(avr_t *a, avr_cycle_count_t how_long)
{
    (void)a;
    (void)how_long;
}

/* While the MCU sleeps, simavr skips to its next timer event. This one comes every
 * POLL_CYCLES, so that the host is polled as often as when the MCU runs. */
static avr_cycle_count_t poll_tick(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)a;
    (void)param;
    return when + POLL_CYCLES;
}

/* Set up what every reset undoes: the poll tick, and simavr's "strict level triggering" (on
 * after every reset), which polls an external interrupt's pin on every cycle while it reads
 * low. The firmware triggers INT0 on the rising edge and leaves INT1 off, so that polling
 * never raises anything; yet here it ran while the released e-stop input read low, and took
 * a quarter of the simulator's time (perf: simavr's cycle timers calling avr_ioctl). */
static void after_reset(void)
{
    avr_extint_set_strict_lvl_trig(avr, 0, 0);
    avr_extint_set_strict_lvl_trig(avr, 1, 0);
    avr_cycle_timer_register(avr, POLL_CYCLES, poll_tick, NULL);
}

/* A reset clears simavr's timers: a poll tick gone means a reset since the last poll. */
static void keep_poll_tick(void)
{
    if (avr_cycle_timer_status(avr, poll_tick, NULL) == 0)
        after_reset();
}

static int load_mcu(const struct options *o)
{
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    int bare = boot_mode && strcmp(o->firmware, "-") == 0;
    if (!bare && elf_read_firmware(o->firmware, &fw) != 0) {
        fprintf(stderr, "uno_sim: cannot read firmware %s\n", o->firmware);
        return 1;
    }
    avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) {
        fprintf(stderr, "uno_sim: simavr has no atmega328p\n");
        return 1;
    }
    avr_init(avr);
    avr->frequency = F_CPU;
    avr->sleep = no_wall_sleep;
    fw.frequency = F_CPU;
    if (!bare)
        avr_load_firmware(avr, &fw);
    avr->log = 1;
    if (boot_mode && optiboot_install(avr, o->bootloader) != 0)
        return 1;
    after_reset();
    return 0;
}

/* The pseudo-terminal the host opens as the board's port: raw, its master end (ours)
 * non-blocking; its name into `name`. In boot mode also the inotify watch of its opens
 * into `opens_fd` (-1 without). 0, or 1 with a message on stderr. */
static int open_pty(char *name, int *opens_fd)
{
    int slave;
    if (openpty(&pty_master, &slave, name, NULL, NULL) != 0) {
        perror("uno_sim: openpty");
        return 1;
    }
    struct termios tio;
    tcgetattr(slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
    fcntl(pty_master, F_SETFL, fcntl(pty_master, F_GETFL) | O_NONBLOCK);
    *opens_fd = -1;
    if (!boot_mode)
        return 0; /* the slave stays open: the pty lives while nobody else holds it */
    close(slave); /* so that the master sees each open of the pty (reads fail with EIO
                     while nobody holds it) */
    /* The EIO alone misses a close and an open that fall between two polls (avrdude
       exits and the host opens the port again within a few ms, while a loaded machine
       does not run us): inotify queues every open and close of the pty, so none is
       missed. Without it, the EIO is the fallback. */
    *opens_fd = inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
    if (*opens_fd >= 0 && inotify_add_watch(*opens_fd, name, IN_OPEN | IN_CLOSE) < 0) {
        close(*opens_fd);
        *opens_fd = -1;
    }
    return 0;
}

/* UART0 bridged to the pty on our own callbacks; returns the UART's input IRQ. */
static avr_irq_t *attach_uart(void)
{
    /* simavr echoes every transmitted byte to stderr by default: not wanted here (a flash's
       read-back, or a long run, would fill a pipe nobody reads and freeze the simulation).
       In boot mode also no 1 us wall-time sleep on each poll of an empty receiver, which
       slows Optiboot's polling loop a thousandfold: its 1 s watchdog would take minutes. */
    uint32_t uart_flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &uart_flags);
    uart_flags &= ~(uint32_t)AVR_UART_FLAG_STDIO;
    if (boot_mode)
        uart_flags &= ~(uint32_t)AVR_UART_FLAG_POLL_SLEEP;
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &uart_flags);
    avr_irq_t *uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(
        avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), on_uart_out, NULL);
    avr_irq_register_notify(
        avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), on_xon, NULL);
    avr_irq_register_notify(
        avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), on_xoff, NULL);
    return uart_in;
}

/* The outputs logged (STEP, DIR: PORTD 4-7; ENABLE: PORTB 0) and the inputs driven (the
 * endstops at their levels for the arm's start, the e-stop released); returns the e-stop
 * input's IRQ. */
static avr_irq_t *attach_pins(void)
{
    for (uintptr_t pin = 4; pin <= 7; pin++)
        avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), (int)pin),
                                on_pin, (void *)pin);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 0), on_pin,
                            (void *)(uintptr_t)8);
    for (int i = 0; i < n_endstops; i++)
        endstops[i].irq = input_irq(endstops[i].pin);
    update_endstops(1);
    avr_irq_t *estop_irq = input_irq(2);
    drive_input(estop_irq, 2, 0);
    return estop_irq;
}

static void install_signals(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGUSR1, &sa, NULL);
    sigaction(SIGUSR2, &sa, NULL);
    sigaction(SIGQUIT, &sa, NULL); /* prints the program counter: where a firmware hangs */
}

/* Count the pacing and the polling from the current cycle and wall time. */
static void restart_pacing(struct loop *l)
{
    l->t0 = wall_seconds();
    l->cycle0 = avr->cycle;
    l->next_poll = avr->cycle + POLL_CYCLES;
}

/* After a reset that restarted the cycle count: the log's clock goes on from where it was. */
static void continue_clock(uint64_t before)
{
    if (avr->cycle < before)
        cycle_base += before - avr->cycle;
}

/* The DTR reset of an opened port (boot mode): the MCU restarts in Optiboot. */
static void dtr_reset(struct loop *l)
{
    log_edge(255, 0);
    uint64_t before = avr->cycle;
    optiboot_external_reset(avr);
    own_reset = 1;
    continue_clock(before);
    uart_xon = 1;
    l->last_cycle = avr->cycle;
    restart_pacing(l);
}

/* Every 20 ms of simulated time: flush the pin log (it can be watched while the run goes
 * on) and look whether the parent is gone. */
static void watch_parent(struct loop *l)
{
    uint64_t slot = (cycle_base + avr->cycle) / (F_CPU / 50);
    if (slot == l->flushed_slot)
        return;
    l->flushed_slot = slot;
    fflush(pin_log);
    if (!l->parent_gone_at && getppid() != l->parent) {
        l->parent_gone_at = avr->cycle;
        log_edge(253, 0);
    }
}

/* What the signal handlers asked for: the program counter, e-stop presses, a reset. */
static void handle_requests(struct loop *l)
{
    if (where_requested) {
        where_requested = 0;
        fprintf(stderr, "uno_sim: pc 0x%04x sp 0x%04x cycle %llu\n", (unsigned)avr->pc,
                (unsigned)(avr->data[0x5D] | (avr->data[0x5E] << 8)),
                (unsigned long long)avr->cycle);
    }
    while (estop_toggles > 0) {
        estop_toggles--;
        estop_level = !estop_level;
        drive_input(l->estop_irq, 2, estop_level);
    }
    if (reset_requested) {
        reset_requested = 0;
        log_edge(255, 0);
        uint64_t before = avr->cycle;
        if (boot_mode)
            optiboot_external_reset(avr); /* the reset button, as the DTR line */
        else
            avr_reset(avr);
        own_reset = 1;
        continue_clock(before);
        uart_xon = 1;
        l->last_cycle = avr->cycle;
    }
}

/* Boot mode: each first open of the pty, as inotify queued them, is a DTR reset. */
static void watch_opens(struct loop *l)
{
    char events[4096] __attribute__((aligned(__alignof__(struct inotify_event))));
    ssize_t got;
    while ((got = read(l->opens_fd, events, sizeof events)) > 0) {
        for (char *e = events; e < events + got;) {
            const struct inotify_event *ev = (const struct inotify_event *)e;
            if ((ev->mask & IN_OPEN) && l->opens++ == 0) {
                /* bytes a closed port had sent are lost with the reset */
                l->in_pos = l->in_len = 0;
                dtr_reset(l);
            }
            if ((ev->mask & IN_CLOSE) && l->opens > 0)
                l->opens--;
            e += sizeof *ev + ev->len;
        }
    }
    port_open = l->opens > 0;
}

/* Once every byte read was handed on: read what the host sent since. In boot mode without
 * inotify, a read's EIO says nobody holds the pty, and its end an open: a DTR reset. */
static void read_host(struct loop *l)
{
    if (l->in_pos != l->in_len)
        return;
    ssize_t n = read(pty_master, l->inbuf, sizeof l->inbuf);
    l->in_pos = 0;
    l->in_len = n > 0 ? (size_t)n : 0;
    if (boot_mode && l->opens_fd < 0) {
        int open_now = !(n < 0 && errno == EIO);
        if (open_now && !port_open)
            dtr_reset(l);
        port_open = open_now;
    }
}

/* The host's bytes into the UART while it takes them (XON), through the fault schedule; a
 * stall (--stall) holds them back for its time. */
static void feed_uart(struct loop *l)
{
    while (uart_xon && l->in_pos < l->in_len) {
        if (stalling == 1) {
            if (cycle_base + avr->cycle < stall_until)
                return;
            stalling = 2; /* over, once */
            log_edge(252, 0);
        }
        if (stalling == 0 && stall_index >= 0 && sent[0] == (uint64_t)stall_index) {
            stalling = 1;
            stall_until = cycle_base + avr->cycle + stall_cycles;
            log_edge(252, 1);
            return;
        }
        uint8_t out[2];
        int n = apply_faults(0, l->inbuf[l->in_pos++], out);
        for (int i = 0; i < n; i++) {
            log_edge(254, out[i]);
            avr_raise_irq(l->uart_in, out[i]);
        }
    }
}

#define MAX_LAG_S 0.005 /* behind the wall clock by more than this: count on from now */

/* Sleep while the simulation is ahead of the wall clock (times --speed). When it has fallen
 * behind (the simulator did not get the CPU: on a loaded machine, or a container's CPU quota
 * throttling every process of a test at once), it does not race to catch up: that would
 * squeeze the stall into a burst of simulated time in which the host, stalled too, seemed
 * silent, and the board's watchdog would stop a host that never missed a heartbeat. The
 * pacing counts on from now instead: simulated time stood still while the simulator could
 * not run, as the host's did. */
static void pace(struct loop *l)
{
    /* how far ahead [wall-clock s] */
    double ahead = (double)(avr->cycle - l->cycle0) / F_CPU / l->speed - (wall_seconds() - l->t0);
    if (ahead > 0.002)
        usleep((useconds_t)(ahead * 1e6));
    else if (ahead < -MAX_LAG_S)
        restart_pacing(l);
}

/* Run the MCU until a stop is asked for, the MCU stops (status 1) or 2 s of simulated time
 * after the parent died; the host is polled every POLL_CYCLES. */
static int run(struct loop *l)
{
    restart_pacing(l);
    l->last_cycle = 0;
    l->last_pc = avr->pc;
    while (!stop_requested) {
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "uno_sim: the MCU stopped (state %d)\n", state);
            return 1;
        }
        if (avr->cycle < l->last_cycle) {
            /* simavr's reset (ours, or the watchdog's) restarts the cycle count: restart the
               pacing and the polling from there, or both would wait for the old count. The
               log's clock goes on; a reset that is not ours is the MCU's watchdog. */
            continue_clock(l->last_cycle);
            restart_pacing(l);
            if (l->parent_gone_at > avr->cycle)
                l->parent_gone_at = avr->cycle ? avr->cycle : 1; /* count the 2 s from here */
        }
        l->last_cycle = avr->cycle;
        /* The MCU's watchdog resets it inside avr_run: the program counter is back at the
           reset vector. (Not in boot mode, where Optiboot's own exit is a watchdog reset.) */
        if (avr->pc == avr->reset_pc && l->last_pc != avr->reset_pc && !own_reset && !boot_mode)
            log_edge(255, 1);
        own_reset = 0;
        l->last_pc = avr->pc;
        if (avr->cycle < l->next_poll)
            continue;
        l->next_poll = avr->cycle + POLL_CYCLES;
        keep_poll_tick();
        watch_parent(l);
        if (l->parent_gone_at && avr->cycle - l->parent_gone_at > 2 * F_CPU)
            return 0;
        handle_requests(l);
        if (l->opens_fd >= 0)
            watch_opens(l);
        read_host(l);
        feed_uart(l);
        pace(l);
    }
    return 0;
}

int main(int argc, char **argv)
{
    struct options o;
    int bad = parse_args(argc, argv, &o);
    if (bad)
        return bad;
    if (load_mcu(&o) != 0)
        return 1;
    pin_log = fopen(o.pin_log, "wb");
    if (!pin_log) {
        perror("uno_sim: pin log");
        return 1;
    }
    static struct loop l; /* static: its input buffer is large */
    char name[256];
    if (open_pty(name, &l.opens_fd) != 0)
        return 1;
    l.speed = o.speed;
    l.uart_in = attach_uart();
    l.estop_irq = attach_pins();
    l.parent = getppid();
    install_signals();

    printf("PTY %s\n", name);
    fflush(stdout);

    int status = run(&l);
    fflush(pin_log);
    fclose(pin_log);
    if (tx_dropped)
        fprintf(stderr, "uno_sim: %lu bytes to the host dropped (it did not read them)\n",
                tx_dropped);
    if (fault_rate > 0)
        for (int d = 0; d < 2; d++)
            fprintf(stderr, "FAULTS %s sent %llu corrupt %lu drop %lu dup %lu\n",
                    d ? "board" : "host", (unsigned long long)sent[d], fault_counts[d][0],
                    fault_counts[d][1], fault_counts[d][2]);
    return status;
}
