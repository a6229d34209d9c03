/* uno_sim: an Arduino UNO (ATmega328P, 16 MHz) in simavr, for testing the firmware without a
 * board. UART0 is bridged to a pseudo-terminal on our own IRQ callbacks (simavr's uart_pty
 * part stalls after a few hundred unanswered bytes), and every edge of the STEP, DIR and
 * ENABLE pins is logged with its cycle count.
 *
 *   uno_sim FIRMWARE.elf PIN_LOG [--fast] [--bootloader OPTIBOOT.hex]
 *
 * Prints "PTY <path>" on a line of stdout, then runs until SIGTERM or SIGINT.
 * SIGUSR1 resets the MCU (a firmware reset mid-run). Without --fast the simulation is paced
 * to the wall clock, so that host time-outs mean what they mean with a real board.
 *
 * The pin log is a sequence of 10-byte little-endian records: cycle u64, pin u8, level u8.
 * Pins 4-7 are PORTD 4-7 (STEP0, DIR0, STEP1, DIR1), 8 is PORTB 0 (ENABLE, active low);
 * pin 255 marks a reset.
 *
 * --bootloader: the board as shipped, Optiboot in its boot section (hw/sim/optiboot.c), and
 * the DTR reset: each time a program opens the pty the MCU gets an external reset, as an UNO
 * does when its port is opened. FIRMWARE may then be "-", a board with no sketch yet. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <pty.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <avr_ioport.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_irq.h>

#include "optiboot.h"

#define F_CPU 16000000UL
#define POLL_CYCLES 800 /* 50 us of simulated time between pty polls */

static volatile sig_atomic_t stop_requested, reset_requested;
static FILE *pin_log;
static avr_t *avr;
static int pty_master = -1;
static int uart_xon = 1;
static int boot_mode, port_open; /* --bootloader; a program holds the pty's other end */

static void on_signal(int sig)
{
    if (sig == SIGUSR1)
        reset_requested = 1;
    else
        stop_requested = 1;
}

static void log_edge(uint8_t pin, uint8_t level)
{
    uint8_t rec[10];
    uint64_t c = avr->cycle;
    for (int i = 0; i < 8; i++)
        rec[i] = (uint8_t)(c >> (8 * i));
    rec[8] = pin;
    rec[9] = level;
    fwrite(rec, sizeof rec, 1, pin_log);
}

static void on_pin(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    log_edge((uint8_t)(uintptr_t)param, (uint8_t)(value & 1));
}

static void on_uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    uint8_t b = (uint8_t)value;
    if (boot_mode && !port_open)
        return; /* nobody listening: an UNO's bytes are lost on the USB bridge */
    while (write(pty_master, &b, 1) < 0 && errno == EAGAIN)
        usleep(50);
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

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: %s FIRMWARE.elf PIN_LOG [--fast] [--bootloader HEX]\n",
                argv[0]);
        return 2;
    }
    int fast = 0;
    const char *bootloader = NULL;
    for (int i = 3; i < argc; i++) {
        if (strcmp(argv[i], "--fast") == 0)
            fast = 1;
        else if (strcmp(argv[i], "--bootloader") == 0 && i + 1 < argc)
            bootloader = argv[++i];
    }
    boot_mode = bootloader != NULL;

    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    int bare = boot_mode && strcmp(argv[1], "-") == 0;
    if (!bare && elf_read_firmware(argv[1], &fw) != 0) {
        fprintf(stderr, "uno_sim: cannot read firmware %s\n", argv[1]);
        return 1;
    }
    avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) {
        fprintf(stderr, "uno_sim: simavr has no atmega328p\n");
        return 1;
    }
    avr_init(avr);
    avr->frequency = F_CPU;
    fw.frequency = F_CPU;
    if (!bare)
        avr_load_firmware(avr, &fw);
    avr->log = 1;
    if (boot_mode && optiboot_install(avr, bootloader) != 0)
        return 1;

    pin_log = fopen(argv[2], "wb");
    if (!pin_log) {
        perror("uno_sim: pin log");
        return 1;
    }

    int slave;
    char name[256];
    if (openpty(&pty_master, &slave, name, NULL, NULL) != 0) {
        perror("uno_sim: openpty");
        return 1;
    }
    struct termios tio;
    tcgetattr(slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
    fcntl(pty_master, F_SETFL, fcntl(pty_master, F_GETFL) | O_NONBLOCK);
    if (boot_mode)
        close(slave); /* so that the master sees each open of the pty (reads fail with EIO
                         while nobody holds it) */

    if (boot_mode) {
        /* simavr echoes UART lines to stderr (a flash's read-back would fill the pipe), and
           sleeps 1 us of wall time on each poll of an empty receiver, which slows Optiboot's
           polling loop a thousandfold: its 1 s watchdog would take many minutes. */
        uint32_t uart_flags = 0;
        avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &uart_flags);
        uart_flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
        avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &uart_flags);
    }
    avr_irq_t *uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(
        avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), on_uart_out, NULL);
    avr_irq_register_notify(
        avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), on_xon, NULL);
    avr_irq_register_notify(
        avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), on_xoff, NULL);
    for (uintptr_t pin = 4; pin <= 7; pin++)
        avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), (int)pin),
                                on_pin, (void *)pin);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 0), on_pin,
                            (void *)(uintptr_t)8);

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGUSR1, &sa, NULL);

    printf("PTY %s\n", name);
    fflush(stdout);

    uint8_t inbuf[4096];
    size_t in_len = 0, in_pos = 0;
    double t0 = wall_seconds();
    uint64_t cycle0 = avr->cycle, next_poll = avr->cycle + POLL_CYCLES, last_cycle = 0;
    int status = 0;
    while (!stop_requested) {
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "uno_sim: the MCU stopped (state %d)\n", state);
            status = 1;
            break;
        }
        if (avr->cycle < last_cycle) {
            /* simavr's reset (ours, or the watchdog's) restarts the cycle count: restart the
               pacing and the polling from there, or both would wait for the old count. */
            t0 = wall_seconds();
            cycle0 = avr->cycle;
            next_poll = avr->cycle + POLL_CYCLES;
        }
        last_cycle = avr->cycle;
        if (avr->cycle < next_poll)
            continue;
        next_poll = avr->cycle + POLL_CYCLES;
        if (reset_requested) {
            reset_requested = 0;
            log_edge(255, 0);
            if (boot_mode)
                optiboot_external_reset(avr); /* the reset button, as the DTR line */
            else
                avr_reset(avr);
            uart_xon = 1;
        }
        if (in_pos == in_len) {
            ssize_t n = read(pty_master, inbuf, sizeof inbuf);
            in_pos = 0;
            in_len = n > 0 ? (size_t)n : 0;
            if (boot_mode) {
                int open_now = !(n < 0 && errno == EIO);
                if (open_now && !port_open) {
                    log_edge(255, 0);
                    optiboot_external_reset(avr); /* the DTR reset of an opened port */
                    uart_xon = 1;
                    last_cycle = 0;
                    t0 = wall_seconds();
                    cycle0 = avr->cycle;
                    next_poll = avr->cycle + POLL_CYCLES;
                }
                port_open = open_now;
            }
        }
        while (uart_xon && in_pos < in_len)
            avr_raise_irq(uart_in, inbuf[in_pos++]);
        if (!fast) {
            double ahead = (double)(avr->cycle - cycle0) / F_CPU - (wall_seconds() - t0);
            if (ahead > 0.002)
                usleep((useconds_t)(ahead * 1e6));
        }
    }
    fflush(pin_log);
    fclose(pin_log);
    return status;
}
