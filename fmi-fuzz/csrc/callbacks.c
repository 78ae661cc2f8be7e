/*
 * The host callbacks fmi-fuzz gives every FMU instance, written in C because FMI's logger is a
 * printf-style variadic function (fmi2CallbackLogger) that stable Rust cannot define.
 *
 * fz_logger formats the message with vsnprintf (so conversion specifications the FMU sends are
 * expanded with the arguments it passed) and forwards the text to the Rust sink registered with
 * fz_set_sink. It never dereferences componentEnvironment: the Rust side treats it as an id.
 */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>

/* The Rust receiver: environment, instance name, status, category, formatted text, the length
 * vsnprintf reported (may exceed the buffer: the text was truncated). */
typedef void (*fz_sink_fn)(void *environment, const char *instance_name, int status,
                           const char *category, const char *text, long long full_length);

static fz_sink_fn fz_sink = NULL;

void fz_set_sink(fz_sink_fn sink) { fz_sink = sink; }

/* Same parameter list as fmi2CallbackLogger (fmi2Status is a C enum, passed as int). */
void fz_logger(void *environment, const char *instance_name, int status, const char *category,
               const char *message, ...) {
    char text[4096];
    long long full = 0;
    text[0] = '\0';
    if (message != NULL) {
        va_list args;
        va_start(args, message);
        full = vsnprintf(text, sizeof text, message, args);
        va_end(args);
    }
    if (fz_sink != NULL) {
        fz_sink(environment, instance_name, status, category, text, full);
    }
}

/* fmi2CallbackAllocateMemory / fmi2CallbackFreeMemory: calloc and free, as FMI 2.0 specifies. */
void *fz_allocate(size_t count, size_t size) { return calloc(count, size); }

void fz_free(void *pointer) { free(pointer); }

/* fmi2StepFinished: never expected (no asynchronous steps are requested), but a valid function. */
void fz_step_finished(void *environment, int status) {
    (void)environment;
    (void)status;
}

/* Output checks done in C, so that an output buffer the FMU left uninitialised is only ever
 * read here (valgrind then reports the read as a use of uninitialised memory). */
size_t fz_count_nonfinite(const double *values, size_t n) {
    size_t bad = 0;
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(values[i])) {
            bad++;
        }
    }
    return bad;
}

size_t fz_count_not_boolean(const int *values, size_t n) {
    size_t bad = 0;
    for (size_t i = 0; i < n; i++) {
        if (values[i] != 0 && values[i] != 1) {
            bad++;
        }
    }
    return bad;
}
