/* ATmega328P (Arduino UNO, 16 MHz): pins, UART0 and Timer1; wiring in hw/README.md.
 * STEP/DIR on D4-D7 (PORTD 4-7), ENABLE on D8 (PB0, active low), the e-stop button on D2
 * (INT0, normally closed to GND, pull-up: pressed or a broken wire reads high), endstops on
 * D9-D12 or A0-A5. Timer1 runs free at 2 MHz; compare A times the shoulder, B the elbow.
 * Timer2 interrupts at 1 kHz: the millisecond clock and the host watchdog. The MCU's own
 * watchdog resets the board if the main loop stops running. */
#ifdef __AVR__
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#ifdef P2R_TEST_HOOKS
#include <util/delay.h>
#endif

#include "board.h"
#include "protocol.h"

#define STEP0 (1 << PD4)
#define DIR0 (1 << PD5)
#define STEP1 (1 << PD6)
#define DIR1 (1 << PD7)
#define ENABLE_N (1 << PB0)
#define ESTOP_IN (1 << PD2)

#define RX_SIZE 128 /* power of two */
static volatile uint8_t rx_buf[RX_SIZE];
static volatile uint8_t rx_head, rx_tail;
volatile uint8_t g_estop;

/* Stop both axes now, drivers off, from an interrupt: the position is unknown after it. */
static inline __attribute__((always_inline)) void stop_now(uint8_t error)
{
    TIMSK1 &= (uint8_t) ~((1 << OCIE1A) | (1 << OCIE1B));
    PORTB |= ENABLE_N;
    stepgen_stop_all(&g_stepgen, error);
}

static inline __attribute__((always_inline)) void emergency_stop(void)
{
    stop_now(P2R_ERR_ESTOP);
    g_estop = 1;
}

static uint8_t reset_cause;
static volatile uint32_t ms_count;
static volatile uint32_t heard_at; /* ms_count when the host was last heard */
static volatile uint16_t host_timeout_ms = P2R_DEFAULT_HOST_TIMEOUT_MS;

void board_init(void)
{
    cli();
    /* After a watchdog reset the watchdog stays on at its shortest time: note why the board
     * reset, then set the watchdog's time before anything else can take long. */
    reset_cause = (uint8_t)(MCUSR & 0x0F); /* PORF, EXTRF, BORF, WDRF: P2R_RESET_* */
    MCUSR = 0;
    wdt_enable(WDTO_120MS);
    /* The level before the direction: ENABLE must never be driven low (on) at boot. */
    PORTB |= ENABLE_N;
    DDRB |= ENABLE_N;
    PORTD &= (uint8_t) ~(STEP0 | DIR0 | STEP1 | DIR1);
    DDRD |= STEP0 | DIR0 | STEP1 | DIR1;
    DDRD &= (uint8_t)~ESTOP_IN;
    PORTD |= ESTOP_IN; /* pull-up */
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
    /* Timer2: CTC at 16 MHz / 64 / 250 = 1 kHz. */
    TCCR2A = (1 << WGM21);
    TCCR2B = (1 << CS22);
    OCR2A = 249;
    TCNT2 = 0;
    TIFR2 = (1 << OCF2A);
    TIMSK2 = (1 << OCIE2A);
    /* INT0 on the rising edge: the e-stop pressed. Its vector outranks the step timer's. */
    EICRA = (uint8_t)((EICRA & ~((1 << ISC01) | (1 << ISC00))) | (1 << ISC01) | (1 << ISC00));
    EIFR = (1 << INTF0);
    EIMSK |= (1 << INT0);
    sei();
}

ISR(INT0_vect) { emergency_stop(); }

/* The millisecond clock, and the host watchdog: it runs here, not in the main loop, so that
 * it stops the axes even when the loop is stuck. Interrupts are back on at once, so that a
 * step due meanwhile is not delayed by it (nothing else writes its variables); the stop
 * itself runs with them off. */
ISR(TIMER2_COMPA_vect, ISR_NOBLOCK)
{
    uint32_t now = ms_count + 1;
    ms_count = now;
    if (!(PORTB & ENABLE_N) && now - heard_at > host_timeout_ms) {
        cli();
        stop_now(P2R_ERR_WATCHDOG);
    }
}

uint32_t board_millis(void)
{
    uint8_t s = board_irq_save();
    uint32_t now = ms_count;
    board_irq_restore(s);
    return now;
}

void board_host_heard(void)
{
    uint8_t s = board_irq_save();
    heard_at = ms_count;
    board_irq_restore(s);
}

void board_set_host_timeout(uint16_t timeout_ms)
{
    uint8_t s = board_irq_save();
    host_timeout_ms = timeout_ms;
    board_irq_restore(s);
}

void board_kick_watchdog(void) { wdt_reset(); }

uint8_t board_reset_cause(void) { return reset_cause; }

#ifdef P2R_TEST_HOOKS
void board_block_interrupts_us(uint16_t us)
{
    uint8_t s = board_irq_save();
    while (us--)
        _delay_us(1);
    board_irq_restore(s);
}
#endif

ISR(USART_RX_vect)
{
    static uint8_t stop_run;
    uint8_t b = UDR0;
    /* The stop byte never occurs inside a frame (it is escaped there), so two in a row are
     * the host's e-stop, handled here without waiting behind queued frames. One alone is
     * taken for a corrupted byte and dropped. */
    if (b == P2R_STOP_BYTE) {
        if (++stop_run >= P2R_STOP_RUN)
            emergency_stop();
        return;
    }
    stop_run = 0;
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

/* Transmission from a ring, drained by the UDRE interrupt: the main loop never waits for
 * the line. simavr 1.6 never raises UDRE again once UCSR0B was written 0, as the Arduino
 * core's init() does; board_uart_service() then sends a byte itself when the interrupt has
 * been silent for longer than a byte takes (on a real UNO that never happens). */
#define TX_SIZE 128 /* power of two */
static volatile uint8_t tx_buf[TX_SIZE];
static volatile uint8_t tx_head, tx_tail;
static uint16_t tx_last; /* TCNT1 when a byte last went out */

ISR(USART_UDRE_vect)
{
    if (tx_tail == tx_head) {
        UCSR0B &= (uint8_t)~(1 << UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail = (uint8_t)((tx_tail + 1) & (TX_SIZE - 1));
    tx_last = TCNT1;
}

uint8_t board_uart_room(void)
{
    return (uint8_t)((tx_tail - tx_head - 1) & (TX_SIZE - 1));
}

void board_uart_service(void)
{
    uint8_t s = board_irq_save();
    if (tx_tail != tx_head && (uint16_t)(TCNT1 - tx_last) > 160) { /* 80 us: two bytes' time */
        UDR0 = tx_buf[tx_tail];
        tx_tail = (uint8_t)((tx_tail + 1) & (TX_SIZE - 1));
        tx_last = TCNT1;
    }
    board_irq_restore(s);
}

void board_uart_write(const uint8_t *data, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        while (!board_uart_room())
            board_uart_service(); /* full: wait for the line (rare: replies are short) */
        uint8_t s = board_irq_save();
        if (tx_tail == tx_head)
            tx_last = TCNT1; /* an idle line: time the silence from now */
        tx_buf[tx_head] = data[i];
        tx_head = (uint8_t)((tx_head + 1) & (TX_SIZE - 1));
        UCSR0B |= (1 << UDRIE0);
        board_irq_restore(s);
    }
}

uint8_t board_irq_save(void)
{
    uint8_t s = SREG;
    cli();
    return s;
}

void board_irq_restore(uint8_t saved) { SREG = saved; }

void board_idle(void)
{
    cli();
    /* The transmit check also keeps board_uart_service() polled while a reply goes out. */
    if (rx_tail == rx_head && tx_tail == tx_head) {
        set_sleep_mode(SLEEP_MODE_IDLE);
        sleep_enable();
        /* The instruction after sei runs before any interrupt: an interrupt that comes
           between the check and the sleep wakes it instead of being slept through. */
        sei();
        sleep_cpu();
        sleep_disable();
    }
    sei();
}

void board_enable_drivers(uint8_t on)
{
    if (on)
        PORTB &= (uint8_t)~ENABLE_N;
    else
        PORTB |= ENABLE_N;
}

uint8_t board_drivers_enabled(void) { return !(PORTB & ENABLE_N); }


uint8_t board_input(uint8_t pin, volatile uint8_t **reg, uint8_t *mask)
{
    /* Read-modify-writes of a variable bit: with interrupts off, or an interrupt switching
     * ENABLE (PORTB 0) off between the read and the write would be undone. */
    uint8_t s = board_irq_save();
    uint8_t ok = 1;
    if (pin >= 9 && pin <= 12) {
        *mask = (uint8_t)(1u << (pin - 8));
        DDRB &= (uint8_t)~*mask;
        PORTB |= *mask;
        *reg = &PINB;
    } else if (pin >= 14 && pin <= 19) {
        *mask = (uint8_t)(1u << (pin - 14));
        DDRC &= (uint8_t)~*mask;
        PORTC |= *mask;
        *reg = &PINC;
    } else {
        ok = 0;
    }
    board_irq_restore(s);
    return ok;
}

uint8_t board_estop_input(void) { return (PIND & ESTOP_IN) != 0; }

void board_start_axes(uint8_t mask, uint16_t delay)
{
    uint8_t s = board_irq_save();
    uint16_t at = (uint16_t)(TCNT1 + delay);
    if (mask & 1) {
        if (g_stepgen.axis[0].flags & P2R_FLAG_DIR) PORTD |= DIR0; else PORTD &= (uint8_t)~DIR0;
        OCR1A = at;
        TIFR1 = (1 << OCF1A);
        TIMSK1 |= (1 << OCIE1A);
    }
    if (mask & 2) {
        if (g_stepgen.axis[1].flags & P2R_FLAG_DIR) PORTD |= DIR1; else PORTD &= (uint8_t)~DIR1;
        OCR1B = at;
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
 * (about 2 us). A step towards a triggered endstop is not made. */

#define LATE_MARGIN 4 /* ticks: a compare this close to now may be missed */

/* Set an axis' next compare `interval` ticks after its last one. Returns 1 if that moment
 * has passed, or is too close to be sure of: the timer would only match it a whole 16-bit
 * wrap (32.8 ms) later, so the caller stops with P2R_ERR_LATE instead ("timer too close"). */
static inline __attribute__((always_inline)) uint8_t rearm(uint8_t axis, uint16_t interval)
{
    uint16_t at;
    if (axis) {
        at = (uint16_t)(OCR1B + interval);
        OCR1B = at;
    } else {
        at = (uint16_t)(OCR1A + interval);
        OCR1A = at;
    }
    uint16_t ahead = (uint16_t)(at - TCNT1);
    return ahead > interval || ahead < LATE_MARGIN;
}

static inline __attribute__((always_inline)) uint8_t wants_pulse(uint8_t axis)
{
    const p2r_axis *x = &g_stepgen.axis[axis];
    return x->active && !x->starting && !(x->flags & P2R_FLAG_DWELL);
}

enum { PULSE = 1, HIT = 2, WAIT = 3 };

/* What a due event of `axis` does at its switch: pulse, the switch met, or (homing, the
 * switch not yet confirmed) wait one interval and sample it again. 0: no pulse wanted. */
static inline __attribute__((always_inline)) uint8_t sample(uint8_t axis)
{
    if (!wants_pulse(axis))
        return 0;
    p2r_axis *x = &g_stepgen.axis[axis];
    if (!stepgen_blocked(x)) {
        x->es_count = 0;
        return PULSE;
    }
    return stepgen_switch_confirmed(&g_stepgen, axis) ? HIT : WAIT;
}

/* The bookkeeping of one due event; returns the error that must stop both axes, or 0. */
static inline __attribute__((always_inline)) uint8_t axis_event(uint8_t axis, uint8_t what,
                                                                uint8_t *dir_set,
                                                                uint8_t *dir_clear)
{
    uint8_t own = axis ? (1 << OCIE1B) : (1 << OCIE1A);
    if (what == HIT) {
        TIMSK1 &= (uint8_t)~own;
        return stepgen_endstop(&g_stepgen, axis) ? P2R_ERR_ENDSTOP : 0;
    }
    if (what == WAIT)
        return rearm(axis, g_stepgen.axis[axis].interval) ? P2R_ERR_LATE : 0;
    p2r_step_action act = stepgen_event(&g_stepgen, axis);
    uint8_t dir = axis ? DIR1 : DIR0;
    if (act.dir)
        *dir_set |= dir;
    else
        *dir_clear |= dir;
    if (act.stop) {
        TIMSK1 &= (uint8_t)~own;
        return act.stop_all ? P2R_ERR_UNDERRUN : 0;
    }
    return rearm(axis, act.interval) ? P2R_ERR_LATE : 0;
}

static inline __attribute__((always_inline)) void service(uint8_t a_due, uint8_t b_due)
{
    uint8_t a = a_due ? sample(0) : 0, b = b_due ? sample(1) : 0;
    uint8_t rise = (uint8_t)((a == PULSE ? STEP0 : 0) | (b == PULSE ? STEP1 : 0));
    PORTD |= rise;
    uint8_t dir_set = 0, dir_clear = 0, stop = 0;
    if (a_due)
        stop |= axis_event(0, a, &dir_set, &dir_clear);
    if (b_due)
        stop |= axis_event(1, b, &dir_set, &dir_clear);
    if (stop)
        stop_now(stop); /* both pulses of this tick are counted; nothing after it */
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
