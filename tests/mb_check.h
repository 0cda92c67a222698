/* The checks of the C tests (tests/test_libmb.c, tests/test_mb_live.c): CHECK(cond, format, ...)
 * counts a pass, or prints the failed condition and the message; each program ends with
 * printf("%d passed, %d failed\n", passed, failed), the closing line test runners read. */
#ifndef MB_CHECK_H
#define MB_CHECK_H

#include <stdio.h>

static int passed, failed;

#define CHECK(cond, ...)                                                                           \
    do {                                                                                           \
        if (cond) {                                                                                \
            ++passed;                                                                              \
        } else {                                                                                   \
            ++failed;                                                                              \
            printf("FAILED %s:%d: %s: ", __FILE__, __LINE__, #cond);                               \
            printf(__VA_ARGS__);                                                                   \
            printf("\n");                                                                          \
        }                                                                                          \
    } while (0)

#endif /* MB_CHECK_H */
