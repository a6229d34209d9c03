/* ATmega328P (Arduino UNO, 16 MHz): pins, UART0 and Timer1; wiring in hw/README.md.
 * STEP/DIR on D4-D7 (PORTD 4-7), ENABLE on D8 (PB0, active low). D2/D3 (INT0/INT1) stay
 * free. Timer1 runs free at 2 MHz; compare A times the shoulder, compare B the elbow. */
#ifdef __AVR__
#include <avr/interrupt.h>
#include <avr/io.h>

#include "board.h"
#include "protocol.h"

#define STEP0 (1 << PD4)
#define DIR0 (1 << PD5)
#define STEP1 (1 << PD6)
#define DIR1 (1 << PD7)
#define ENABLE_N (1 << PB0)

#define RX_SIZE 128 /* power of two */
static volatile uint8_t rx_buf[RX_SIZE];
static volatile uint8_t rx_head, rx_tail;

void board_init(void)
{
    cli();
    DDRD |= STEP0 | DIR0 | STEP1 | DIR1;
    PORTD &= (uint8_t) ~(STEP0 | DIR0 | STEP1 | DIR1);
    DDRB |= ENABLE_N;
    PORTB |= ENABLE_N; /* drivers off until ENABLE */
    /* UART0: 250000 baud, 8N1, receive interrupt. */
    UCSR0A &= (uint8_t) ~((1 << U2X0) | (1 << MPCM0)); /* UDRE0 is the hardware's: leave it */
    UBRR0H = 0;
    UBRR0L = (uint8_t)(F_CPU / (16UL * P2R_BAUD) - 1);
    UCSR0B = (1 << RXEN0) | (1 << TXEN0) | (1 << RXCIE0);
    UCSR0C = (1 << UCSZ01) | (1 << UCSZ00);
    /* Timer1: normal mode, clk/8; the Arduino core's PWM set-up is undone here. */
    TCCR1A = 0;
    TCCR1B = (1 << CS11);
    TCCR1C = 0;
    TIMSK1 = 0;
    TIFR1 = (1 << OCF1A) | (1 << OCF1B) | (1 << TOV1);
    sei();
}

ISR(USART_RX_vect)
{
    uint8_t b = UDR0;
    uint8_t next = (uint8_t)((rx_head + 1) & (RX_SIZE - 1));
    if (next != rx_tail) { /* a full buffer drops the byte; the CRC and resend recover */
        rx_buf[rx_head] = b;
        rx_head = next;
    }
}

int board_uart_read(uint8_t *byte)
{
    if (rx_tail == rx_head)
        return 0;
    *byte = rx_buf[rx_tail];
    rx_tail = (uint8_t)((rx_tail + 1) & (RX_SIZE - 1));
    return 1;
}

void board_uart_write(const uint8_t *data, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        /* Bounded wait: a byte takes 40 us at 250000 baud, so on a real UNO the bound is
         * never reached. simavr 1.6 never raises UDRE again once UCSR0B was written 0, as
         * the Arduino core's init() does; writing anyway restarts its transmitter. */
        for (uint16_t spin = 0; !(UCSR0A & (1 << UDRE0)) && spin < 2000; spin++)
            ;
        UDR0 = data[i];
    }
}

uint8_t board_irq_save(void)
{
    uint8_t s = SREG;
    cli();
    return s;
}

void board_irq_restore(uint8_t saved) { SREG = saved; }

void board_enable_drivers(uint8_t on)
{
    if (on)
        PORTB &= (uint8_t)~ENABLE_N;
    else
        PORTB |= ENABLE_N;
}

void board_start_axes(uint8_t mask, uint16_t delay, const uint16_t first_interval[P2R_AXES])
{
    uint8_t s = board_irq_save();
    uint16_t now = TCNT1;
    if (mask & 1) {
        if (g_stepgen.axis[0].flags & P2R_FLAG_DIR) PORTD |= DIR0; else PORTD &= (uint8_t)~DIR0;
        OCR1A = (uint16_t)(now + delay + first_interval[0]);
        TIFR1 = (1 << OCF1A);
        TIMSK1 |= (1 << OCIE1A);
    }
    if (mask & 2) {
        if (g_stepgen.axis[1].flags & P2R_FLAG_DIR) PORTD |= DIR1; else PORTD &= (uint8_t)~DIR1;
        OCR1B = (uint16_t)(now + delay + first_interval[1]);
        TIFR1 = (1 << OCF1B);
        TIMSK1 |= (1 << OCIE1B);
    }
    board_irq_restore(s);
}

void board_stop_axes(void)
{
    uint8_t s = board_irq_save();
    TIMSK1 &= (uint8_t) ~((1 << OCIE1A) | (1 << OCIE1B));
    board_irq_restore(s);
}

/* The step interrupt. Both axes' events often fall on the same tick (equal rates), so the
 * handler of one also serves the other when its compare flag is already up: both STEP edges
 * rise in one port write, and the second axis does not wait for the first one's
 * bookkeeping. The bookkeeping also keeps the pulses high for the drivers' minimum width
 * (about 2 us). */
static inline __attribute__((always_inline)) void axis_done(uint8_t axis, p2r_step_action act)
{
    if (act.stop) {
        TIMSK1 &= (uint8_t) ~(axis ? (1 << OCIE1B) : (1 << OCIE1A));
    } else if (axis) {
        OCR1B += act.interval;
    } else {
        OCR1A += act.interval;
    }
}

static inline __attribute__((always_inline)) uint8_t wants_pulse(uint8_t axis)
{
    const p2r_axis *x = &g_stepgen.axis[axis];
    return x->active && !(x->flags & P2R_FLAG_DWELL);
}

static inline __attribute__((always_inline)) void service(uint8_t a_due, uint8_t b_due)
{
    uint8_t rise = 0;
    if (a_due && wants_pulse(0))
        rise |= STEP0;
    if (b_due && wants_pulse(1))
        rise |= STEP1;
    PORTD |= rise;
    uint8_t dir_set = 0, dir_clear = 0, underrun = 0;
    if (a_due) {
        p2r_step_action act = stepgen_event(&g_stepgen, 0);
        axis_done(0, act);
        underrun |= act.stop_all;
        if (act.dir) dir_set |= DIR0; else dir_clear |= DIR0;
    }
    if (b_due) {
        p2r_step_action act = stepgen_event(&g_stepgen, 1);
        axis_done(1, act);
        underrun |= act.stop_all;
        if (act.dir) dir_set |= DIR1; else dir_clear |= DIR1;
    }
    if (underrun) {
        /* Both pulses of this tick are counted; nothing after it. */
        stepgen_underrun(&g_stepgen);
        TIMSK1 &= (uint8_t) ~((1 << OCIE1A) | (1 << OCIE1B));
    }
    PORTD &= (uint8_t)~rise;
    PORTD = (uint8_t)((PORTD | dir_set) & ~dir_clear);
}

ISR(TIMER1_COMPA_vect)
{
    uint8_t b_due = (TIFR1 & (1 << OCF1B)) && (TIMSK1 & (1 << OCIE1B));
    if (b_due)
        TIFR1 = (1 << OCF1B); /* served here: its own interrupt must not run as well */
    service(1, b_due);
}

ISR(TIMER1_COMPB_vect)
{
    uint8_t a_due = (TIFR1 & (1 << OCF1A)) && (TIMSK1 & (1 << OCIE1A));
    if (a_due)
        TIFR1 = (1 << OCF1A);
    service(a_due, 1);
}

#endif /* __AVR__ */
