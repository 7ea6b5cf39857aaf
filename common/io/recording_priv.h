/* Internal to common/io: the recording writer's HDF5 helpers shared by recording_h5.c (topics,
 * /gaps) and recording_meta.c (/params, /events, /ServiceStatus_inputs, /t_receive_ns). */
#ifndef EPSIL_IO_RECORDING_PRIV_H
#define EPSIL_IO_RECORDING_PRIV_H

#include <hdf5.h>
#include <stddef.h>
#include <stdint.h>

#include "io/recording_h5.h"

/* An empty 1-D dataset of ftype, unlimited, chunked by chunk_rows, gzip level deflate (0 none). */
hid_t epsil_rec_extendible(hid_t file, const char *name, hid_t ftype, size_t chunk_rows, int deflate);
/* Append n rows of memory type mem at the end of ds (*rows: its row count, advanced). */
int epsil_rec_append_rows(hid_t ds, hid_t mem, uint64_t *rows, const void *data, size_t n);
/* A string / numeric attribute of obj, replaced if present; 0 or -EIO. */
int epsil_rec_attr_string(hid_t obj, const char *name, const char *value);
int epsil_rec_attr_num(hid_t obj, const char *name, hid_t type, const void *value);

/* /params/SECTION groups: one typed attribute per key of the INI text (double when the value is
 * a number, else a string) and "unit.KEY" beside it (from the name suffix). */
int epsil_rec_write_params(hid_t file, const char *ini);

/* The flat ServiceStatus: one row per (sample, input); its memory type. */
typedef struct epsil_rec_status_input_row {
    char service[32];
    uint8_t instance;
    uint64_t seq;
    int64_t t_source_ns;
    uint64_t cycles;
    uint8_t state;
    uint32_t input;          /* index into the sample's inputs */
    epsil_InputStatus in;    /* its members as columns (topic, samples, ...) */
} epsil_rec_status_input_row;
hid_t epsil_rec_status_input_type(void);
/* The rows of n ServiceStatus samples (out: room for n * epsil_STATUS_MAX_INPUTS); returns count. */
size_t epsil_rec_status_flatten(const epsil_ServiceStatus *st, size_t n, epsil_rec_status_input_row *out);

hid_t epsil_rec_event_type(void);

#endif
