/* MCAP files (https://mcap.dev/spec, format version 0): a writer of the indexed form, and the
 * export of a recording into it (epsil export RUN.h5 --mcap OUT.mcap).
 *
 * Layout written: magic, Header, the Schemas and Channels, Chunks (uncompressed, CRC32 of their
 * records) each followed by one Message Index per channel it holds, the Metadata records, Data
 * End; the summary section (Schemas, Channels, Statistics, Chunk Indexes, Metadata Indexes) with
 * its Summary Offsets; Footer (with
 * the summary CRC32), magic. Any MCAP reader (Foxglove, the mcap CLI, @mcap/core) reads it. */
#ifndef EPSIL_IO_MCAP_H
#define EPSIL_IO_MCAP_H

#include <stddef.h>
#include <stdint.h>

#include "core/error.h"

typedef struct epsil_mcap epsil_mcap;

/* chunk_bytes: records per chunk before it is closed (0: 1 MiB). */
int epsil_mcap_open(const char *path, const char *profile, size_t chunk_bytes, epsil_mcap **ret, epsil_error *err);
/* Returns the schema id (>= 1) or < 0. */
int epsil_mcap_schema(epsil_mcap *m, const char *name, const char *encoding, const void *data, size_t len,
                      epsil_error *err);
/* Returns the channel id or < 0. */
int epsil_mcap_channel(epsil_mcap *m, uint16_t schema_id, const char *topic, const char *message_encoding,
                       epsil_error *err);
int epsil_mcap_message(epsil_mcap *m, uint16_t channel, uint32_t sequence, uint64_t log_time,
                       uint64_t publish_time, const void *data, size_t len, epsil_error *err);
/* A Metadata record (name, n key/value pairs), written at the end of the data section. */
int epsil_mcap_metadata(epsil_mcap *m, const char *name, const char *const *keys, const char *const *vals, size_t n,
                        epsil_error *err);
/* Finish (summary, footer, magic), close, and rename into place; m is freed. */
int epsil_mcap_close(epsil_mcap *m, epsil_error *err);
/* Abandon: the partial file is removed; m is freed. */
void epsil_mcap_abort(epsil_mcap *m);

uint32_t epsil_crc32(uint32_t crc, const void *data, size_t len);

/* The recorder file in_h5 as MCAP: one channel per topic that has rows, its JSON schema from the
 * generated field tables (idl/epsil_fields.h), each row a JSON message; log time = the receive
 * time (/t_receive_ns), publish time = t_source_ns, both in UTC ns through the recording's anchor
 * (raw CLOCK_MONOTONIC without one); the root attributes as a Metadata record "recording".
 * counts (may be NULL): messages written per topic (EPSIL_IDL_NTOPICS entries). */
int epsil_recording_to_mcap(const char *in_h5, const char *out_mcap, uint64_t *counts, epsil_error *err);

#endif
