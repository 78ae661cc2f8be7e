/*
 * The host's fmi2CallbackLogger: a real C-variadic function. It formats the FMU's printf
 * format with its arguments (vsnprintf into a stack buffer, or a heap buffer when the message
 * is longer, at most LOG_MAX bytes: an FMU cannot make the host allocate without bound) and
 * forwards the text and its untruncated length to Rust (fmi2_import_log_forward in
 * src/logging.rs, which marks a truncated message).
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

/* The longest formatted message kept, with its NUL; src/logging.rs names the same limit. */
#define LOG_MAX 65536

/* Defined in Rust; receives the formatted message and the format as passed. */
void fmi2_import_log_forward(void *environment, const char *instance_name, int status,
                             const char *category, const char *message, const char *format,
                             size_t full_length);

void fmi2_import_logger(void *environment, const char *instance_name, int status,
                        const char *category, const char *format, ...) {
    char stack[1024];
    va_list args;
    va_list again;
    int needed;
    if (format == NULL) {
        fmi2_import_log_forward(environment, instance_name, status, category, "", NULL, 0);
        return;
    }
    va_start(args, format);
    va_copy(again, args);
    needed = vsnprintf(stack, sizeof stack, format, args);
    va_end(args);
    if (needed < 0) {
        va_end(again);
        fmi2_import_log_forward(environment, instance_name, status, category,
                                "(the FMU's message could not be formatted)", format, 0);
        return;
    }
    if ((size_t)needed < sizeof stack) {
        va_end(again);
        fmi2_import_log_forward(environment, instance_name, status, category, stack, format,
                                (size_t)needed);
        return;
    }
    {
        size_t size = (size_t)needed < LOG_MAX ? (size_t)needed + 1 : LOG_MAX;
        char *heap = malloc(size);
        if (heap == NULL) {
            va_end(again);
            /* Out of memory: the first 1023 bytes are better than nothing. */
            fmi2_import_log_forward(environment, instance_name, status, category, stack, format,
                                    (size_t)needed);
            return;
        }
        vsnprintf(heap, size, format, again);
        va_end(again);
        fmi2_import_log_forward(environment, instance_name, status, category, heap, format,
                                (size_t)needed);
        free(heap);
    }
}
