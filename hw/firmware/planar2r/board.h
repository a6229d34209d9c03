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
void board_enable_drivers(uint8_t on);
uint8_t board_drivers_enabled(void);
/* Ticks since boot; the main loop must call it at least every 32 ms (16-bit timer). */
uint32_t board_clock(void);
/* An endstop input: Arduino pin D9-D12 or A0-A5 (14-19), pull-up on. Returns 0 for any
 * other pin. */
uint8_t board_input(uint8_t pin, volatile uint8_t **reg, uint8_t *mask);
/* The e-stop input reads pressed (or its normally-closed wire is broken). */
uint8_t board_estop_input(void);
uint8_t board_irq_save(void);
void board_irq_restore(uint8_t saved);

#ifdef __cplusplus
}
#endif
#endif
