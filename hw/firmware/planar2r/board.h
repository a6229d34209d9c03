/* What the firmware needs from the board; board_avr.c implements it for the ATmega328P. */
#ifndef PLANAR2R_BOARD_H
#define PLANAR2R_BOARD_H

#include <stddef.h>
#include <stdint.h>

#include "stepgen.h"

#ifdef __cplusplus
extern "C" {
#endif

#define P2R_TICK_HZ 2000000UL /* Timer1 at F_CPU / 8 */
#define P2R_BAUD 250000UL     /* exact on a 16 MHz UNO (UBRR = 3) */

extern p2r_stepgen g_stepgen;
/* Set by the e-stop interrupts (pin or out-of-band bytes); the main loop reports it. */
extern volatile uint8_t g_estop;

void board_init(void);
int board_uart_read(uint8_t *byte);
/* Queue bytes for transmission (waits only while the transmit ring is full). */
void board_uart_write(const uint8_t *data, size_t n);
/* Free bytes in the transmit ring. */
uint8_t board_uart_room(void);
/* Call from the main loop: keeps the transmission going where UDRE does not (simavr). */
void board_uart_service(void);
/* Start the axes in mask together: each one's first event `delay` ticks from now. */
void board_start_axes(uint8_t mask, uint16_t delay);
void board_stop_axes(void);
/* One atomic write to the ENABLE pin: safe against the interrupts that switch it off. */
void board_enable_drivers(uint8_t on);
uint8_t board_drivers_enabled(void);
/* Milliseconds since boot, counted by a 1 kHz timer interrupt. */
uint32_t board_millis(void);
/* The host watchdog, run from that timer interrupt, independent of the main loop: while
 * the drivers are enabled, no frame from the host for `timeout_ms` stops both axes, switches
 * the drivers off and records P2R_ERR_WATCHDOG. board_host_heard() says a frame arrived. */
#define P2R_DEFAULT_HOST_TIMEOUT_MS 250 /* until CONFIGURE sets the host's */
void board_host_heard(void);
void board_set_host_timeout(uint16_t timeout_ms);
/* The MCU's hardware watchdog resets the board unless this is called at least every
 * P2R_HW_WATCHDOG_MS: a hung main loop restarts the board with its outputs off. */
#define P2R_HW_WATCHDOG_MS 120
void board_kick_watchdog(void);
/* Sleep (the MCU's idle mode) until the next interrupt, unless a received byte waits or a
 * reply is still going out. Every input the main loop acts on arrives by an interrupt (a
 * byte, a step, the e-stop) or is timed by the 1 kHz clock, which wakes the loop at least
 * once a millisecond. */
void board_idle(void);
/* Why the board last reset: P2R_RESET_* bits, read once at boot. */
uint8_t board_reset_cause(void);
/* An endstop input: Arduino pin D9-D12 or A0-A5 (14-19), pull-up on. Returns 0 for any
 * other pin. */
uint8_t board_input(uint8_t pin, volatile uint8_t **reg, uint8_t *mask);
/* The e-stop input reads pressed (or its normally-closed wire is broken). */
uint8_t board_estop_input(void);
uint8_t board_irq_save(void);
void board_irq_restore(uint8_t saved);
#ifdef P2R_TEST_HOOKS
/* Test builds only: keep interrupts off for `us` microseconds (a critical section that ran
 * too long). */
void board_block_interrupts_us(uint16_t us);
#endif

#ifdef __cplusplus
}
#endif
#endif
