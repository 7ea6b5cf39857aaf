/* Logging to stderr with a tag (the service or tool name); no global state. */
#ifndef EPSIL_CORE_LOG_H
#define EPSIL_CORE_LOG_H

enum epsil_log_level { EPSIL_LOG_DEBUG, EPSIL_LOG_INFO, EPSIL_LOG_WARN, EPSIL_LOG_ERROR };

void epsil_log(enum epsil_log_level lvl, const char *tag, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

#define epsil_info(tag, ...)  epsil_log(EPSIL_LOG_INFO, tag, __VA_ARGS__)
#define epsil_warn(tag, ...)  epsil_log(EPSIL_LOG_WARN, tag, __VA_ARGS__)
#define epsil_errorf(tag, ...) epsil_log(EPSIL_LOG_ERROR, tag, __VA_ARGS__)

#endif
