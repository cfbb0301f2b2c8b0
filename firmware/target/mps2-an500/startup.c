/*
 * Start-up for the Cortex-M7 of an MPS2 board with the AN500 image (as qemu's
 * mps2-an500 models it): vector table, FPU enable, .data/.bss, semihosting
 * stdio (newlib's librdimon) when built with FEEDRIG_SEMIHOSTING=1, main,
 * exit with its status (the emulator's exit status).
 *
 * Nothing here touches the floating-point unit before CPACR grants access to
 * it (the reset handler is naked: it enables CP10/CP11 first); FPSCR keeps its
 * reset value, which is what the host has too: round to nearest, no
 * flush-to-zero (subnormals kept), default-NaN mode off.
 */
#include <stdint.h>
#include <stdlib.h>

extern uint32_t __stack_top;              /* linker script */
extern uint32_t __data_load, __data_start, __data_end, __bss_start, __bss_end;

int main(void);
#if FEEDRIG_SEMIHOSTING
void initialise_monitor_handles(void);    /* librdimon: opens :tt for stdin/stdout/stderr */
#endif

void reset_handler(void);
void fault_handler(void);
static void start_c(void) __attribute__((noreturn, used));

/* Semihosting call (BKPT 0xAB on M-profile). */
static inline uint32_t semihost(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

/* Any fault: say so on the console and end the emulation with a failure
 * (SYS_EXIT with a run-time-error reason: qemu exits with status 1). */
void fault_handler(void)
{
    semihost(0x04u /* SYS_WRITE0 */, "fault: exception taken on target\n");
    semihost(0x18u /* SYS_EXIT */, (const void *)0x20023u /* ADP_Stopped_RunTimeErrorUnknown */);
    for (;;) {
    }
}

__attribute__((naked)) void reset_handler(void)
{
    /* CPACR (0xE000ED88) |= CP10, CP11 full access; then barriers so the next
     * instruction may use the FPU; then C. */
    __asm__ volatile(
        "ldr r0, =0xE000ED88\n"
        "ldr r1, [r0]\n"
        "orr r1, r1, #(0xF << 20)\n"
        "str r1, [r0]\n"
        "dsb\n"
        "isb\n"
        "b start_c\n");
}

static void start_c(void)
{
    const uint32_t *src = &__data_load;
    for (uint32_t *dst = &__data_start; dst < &__data_end;) {
        *dst++ = *src++;
    }
    for (uint32_t *dst = &__bss_start; dst < &__bss_end;) {
        *dst++ = 0u;
    }
#if FEEDRIG_SEMIHOSTING
    initialise_monitor_handles();
    exit(main());
#else
    (void)main(); /* a drive's main never returns; nothing to report to */
    for (;;) {
    }
#endif
}

/* newlib's exit runs __libc_fini_array, which calls _fini (crti.o's, not
 * linked here: there are no C++ constructors or destructors to run). */
void _init(void);
void _fini(void);
void _init(void) {}
void _fini(void) {}

typedef void (*vector_t)(void);

/* Initial stack pointer, reset, then the system exceptions (all faults end the run). */
__attribute__((section(".isr_vector"), used)) const vector_t g_vectors[16] = {
    (vector_t)(uintptr_t)&__stack_top,
    reset_handler,
    fault_handler, /* NMI */
    fault_handler, /* HardFault */
    fault_handler, /* MemManage */
    fault_handler, /* BusFault */
    fault_handler, /* UsageFault */
    0, 0, 0, 0,
    fault_handler, /* SVCall */
    fault_handler, /* DebugMonitor */
    0,
    fault_handler, /* PendSV */
    fault_handler, /* SysTick (never enabled as an interrupt) */
};
