#!/usr/bin/env python3
"""Field tables of the topic types, generated from the IDL files (python3, stdlib only).

    gen_fields.py OUT.h OUT.c A.idl B.idl ...

For every struct of the IDL files: its members as a table (name, kind, C type, offsetof, element
size, element count, unit, key), the offsets and sizes taken by the C compiler from the types
idlc generates (epsil_NAME.h), and the facts the recorder, the recording reader and the sample
checks need (seq and t_source_ns offsets, the key). The topics are the @topic structs that no
other struct holds as a member, in the order of the files given and of the structs in them (the
order of the cycle, idl/meson.build). Units come from the member names' suffixes (DESIGN.md: SI
units in the names): _Nm -> "N.m", _mps2 -> "m/s^2", ...; counts, flags and states are "1",
strings "". The IDL subset: modules, const long, @key/@topic/@final, octet, unsigned long,
(unsigned) long long, double, string<N>, fixed arrays, members of another struct of the files.
"""
import os
import re
import sys

PRIMITIVES = {
    'octet': ('EPSIL_FIELD_U8', 'uint8_t'),
    'unsigned long': ('EPSIL_FIELD_U32', 'uint32_t'),
    'long long': ('EPSIL_FIELD_I64', 'int64_t'),
    'unsigned long long': ('EPSIL_FIELD_U64', 'uint64_t'),
    'double': ('EPSIL_FIELD_F64', 'double'),
}

# longest suffixes first: _rad_per_s2 before _rad_per_s before _s, _mps2 before _mps
UNITS = [('_rad_per_s2', 'rad/s^2'), ('_rad_per_s', 'rad/s'), ('_mps2', 'm/s^2'), ('_mps', 'm/s'),
         ('_Nm', 'N.m'), ('_ns', 'ns'), ('_us', 'us'), ('_MB', 'MB'), ('_rad', 'rad'), ('_m', 'm'),
         ('_N', 'N'), ('_A', 'A'), ('_s', 's')]

KEYS = {(): 'EPSIL_KEY_NONE', ('side',): 'EPSIL_KEY_SIDE', ('service', 'instance'): 'EPSIL_KEY_SERVICE'}


class IdlError(Exception):
    pass


def unit_of(name, kind):
    if kind in ('EPSIL_FIELD_STR', 'EPSIL_FIELD_STRUCT'):
        return ''
    for suffix, unit in UNITS:
        if len(name) > len(suffix) and name.endswith(suffix):
            return unit
    return '1'


def strip_comments(text):
    text = re.sub(r'/\*.*?\*/', lambda m: '\n' * m.group(0).count('\n'), text, flags=re.S)
    return re.sub(r'//[^\n]*', '', text)


def tokens(text):
    return re.findall(r'@?[A-Za-z_][A-Za-z0-9_]*|\d+|[{}<>\[\];=,:]', text)


class Parser:
    def __init__(self, path, consts):
        self.path = path
        self.toks = tokens(strip_comments(open(path, encoding='utf-8').read()))
        self.i = 0
        self.consts = consts
        self.structs = []

    def peek(self):
        return self.toks[self.i] if self.i < len(self.toks) else None

    def take(self, want=None):
        t = self.peek()
        if t is None or (want is not None and t != want):
            raise IdlError('%s: expected %s, found %s' % (self.path, want or 'a token', t or 'the end'))
        self.i += 1
        return t

    def number(self):
        t = self.take()
        if t.isdigit():
            return int(t)
        if t in self.consts:
            return self.consts[t]
        raise IdlError('%s: %s is not a number or a known const' % (self.path, t))

    def parse(self, module=''):
        while self.peek() is not None and self.peek() != '}':
            t = self.peek()
            if t == 'module':
                self.take()
                name = self.take()
                self.take('{')
                self.parse(name)
                self.take('}')
                self.take(';')
            elif t == 'const':
                self.take()
                while self.peek() != '=':
                    self.take()
                self.take('=')
                name = self.toks[self.i - 2]
                self.consts[name] = self.number()
                self.take(';')
            else:
                self.struct(module)
        return self.structs

    def struct(self, module):
        notes = []
        while self.peek().startswith('@'):
            notes.append(self.take())
        self.take('struct')
        name = self.take()
        self.take('{')
        members = []
        while self.peek() != '}':
            members.append(self.member())
        self.take('}')
        self.take(';')
        self.structs.append({'name': name, 'module': module, 'topic': '@topic' in notes,
                             'members': members, 'file': os.path.basename(self.path)})

    def member(self):
        key = False
        while self.peek().startswith('@'):
            key = key or self.take() == '@key'
        words = []
        strlen = None
        while True:
            t = self.take()
            if t == 'string':
                self.take('<')
                strlen = self.number()
                self.take('>')
                words.append('string')
                continue
            words.append(t)
            if self.peek() in (';', '['):
                break
        name = words.pop()
        count = 1
        if self.peek() == '[':
            self.take('[')
            count = self.number()
            self.take(']')
        self.take(';')
        return {'type': ' '.join(words), 'strlen': strlen, 'name': name, 'count': count, 'key': key}


def c_name(module, name):
    return '%s_%s' % (module, name) if module else name


def upper_snake(name):
    return re.sub(r'(?<=[a-z0-9])(?=[A-Z])', '_', name).upper()


def resolve(structs):
    by_name = {s['name']: s for s in structs}
    nested = set()
    for s in structs:
        s['ctype'] = c_name(s['module'], s['name'])
        for m in s['members']:
            if m['type'] == 'string':
                if m['count'] != 1:
                    raise IdlError('%s.%s: arrays of strings are not supported' % (s['name'], m['name']))
                m['kind'], m['ctype'] = 'EPSIL_FIELD_STR', 'char[%d]' % (m['strlen'] + 1)
            elif m['type'] in PRIMITIVES:
                m['kind'], m['ctype'] = PRIMITIVES[m['type']]
            elif m['type'] in by_name:
                sub = by_name[m['type']]
                if structs.index(sub) > structs.index(s):
                    raise IdlError('%s.%s: %s is declared after it' % (s['name'], m['name'], sub['name']))
                m['kind'], m['ctype'], m['sub'] = 'EPSIL_FIELD_STRUCT', sub['ctype'], sub
                nested.add(sub['name'])
            else:
                raise IdlError('%s.%s: unsupported type %s' % (s['name'], m['name'], m['type']))
            m['unit'] = unit_of(m['name'], m['kind'])
        keys = tuple(m['name'] for m in s['members'] if m['key'])
        if keys not in KEYS:
            raise IdlError('%s: key (%s) is none of the known shapes' % (s['name'], ', '.join(keys)))
        s['key'] = KEYS[keys]
    for s in structs:
        s['is_topic'] = s['topic'] and s['name'] not in nested
    return [s for s in structs if s['is_topic']]


def member_row(s, m):
    T, f = s['ctype'], m['name']
    if m['count'] > 1:
        size = 'sizeof(((%s *)0)->%s[0])' % (T, f)
    else:
        size = 'sizeof(((%s *)0)->%s)' % (T, f)
    sub = ('epsil_idl_fields_%s, %d' % (m['sub']['name'], len(m['sub']['members']))
           if 'sub' in m else 'NULL, 0')
    return ('    { "%s", offsetof(%s, %s), %s, %s, %d, %s, "%s", "%s", %d },'
            % (f, T, f, m['kind'], size, m['count'], sub, m['ctype'], m['unit'], 1 if m['key'] else 0))


def offset_of(s, member):
    if any(m['name'] == member for m in s['members']):
        return 'offsetof(%s, %s)' % (s['ctype'], member)
    return 'EPSIL_FIELD_NONE'


HEADER_TYPES = '''#include <stddef.h>
#include <stdint.h>

/* Member kinds (all topic types are flat @final structs: no pointers, no sequences). */
enum epsil_field_kind {
    EPSIL_FIELD_U8,      /* octet */
    EPSIL_FIELD_U32,     /* unsigned long */
    EPSIL_FIELD_U64,     /* unsigned long long */
    EPSIL_FIELD_I64,     /* long long */
    EPSIL_FIELD_F64,     /* double */
    EPSIL_FIELD_STR,     /* string<N>: char[N+1], NUL terminated */
    EPSIL_FIELD_STRUCT   /* another struct of the IDL files (count > 1: a fixed array of it) */
};

/* How instances of a type are told apart (its @key members). */
enum epsil_key_kind {
    EPSIL_KEY_NONE,      /* unkeyed */
    EPSIL_KEY_SIDE,      /* @key octet side, the first member (0 left, 1 right) */
    EPSIL_KEY_SERVICE    /* @key string service + @key octet instance */
};

typedef struct epsil_field {
    const char *name;                  /* the IDL member name */
    size_t offset;                     /* offsetof in the idlc C struct */
    enum epsil_field_kind kind;
    size_t size;                       /* bytes of one element (STR: capacity incl. NUL) */
    size_t count;                      /* array length, else 1 */
    const struct epsil_field *sub;     /* STRUCT: the members of the element */
    size_t n_sub;
    const char *ctype;                 /* C type of one element: "double", "char[32]", ... */
    const char *unit;                  /* from the name suffix; "1" counts/flags, "" strings */
    int key;                           /* 1: an @key member */
} epsil_field;

#define EPSIL_FIELD_NONE ((size_t)-1)  /* seq_offset / t_source_offset of a type without it */

typedef struct epsil_type_info {
    const char *name;                  /* IDL struct name: DDS topic and dataset name */
    size_t size;                       /* sizeof the idlc C struct */
    size_t seq_offset;                 /* uint64_t seq, or EPSIL_FIELD_NONE */
    size_t t_source_offset;            /* int64_t t_source_ns, or EPSIL_FIELD_NONE */
    enum epsil_key_kind key;
    const epsil_field *fields;
    size_t n_fields;
    const char *module;                /* IDL module ("epsil") */
    const char *ctype;                 /* C type name ("epsil_RigSensors") */
    const char *idl_file;              /* where it is declared ("epsil_rig.idl") */
} epsil_type_info;
'''

HEADER_API = '''
/* Every struct of the IDL files, in file order. */
extern const epsil_type_info epsil_idl_types[EPSIL_IDL_NTYPES];
/* Topic t (enum epsil_idl_topic), NULL if out of range. */
const epsil_type_info *epsil_idl_topic(int t);
/* Topic index of a topic name, -1 if none. */
int epsil_idl_topic_find(const char *name);
/* Any struct of the IDL files by name (topics and nested types), NULL if none. */
const epsil_type_info *epsil_idl_type_find(const char *name);
/* A member of a type by name, NULL if none. */
const epsil_field *epsil_idl_field_find(const epsil_type_info *type, const char *name);
'''

SOURCE_API = '''
const epsil_type_info *epsil_idl_topic(int t)
{
    return t >= 0 && t < EPSIL_IDL_NTOPICS ? topics[t] : NULL;
}

int epsil_idl_topic_find(const char *name)
{
    for (int t = 0; t < EPSIL_IDL_NTOPICS; t++)
        if (strcmp(topics[t]->name, name) == 0)
            return t;
    return -1;
}

const epsil_type_info *epsil_idl_type_find(const char *name)
{
    for (int i = 0; i < EPSIL_IDL_NTYPES; i++)
        if (strcmp(epsil_idl_types[i].name, name) == 0)
            return &epsil_idl_types[i];
    return NULL;
}

const epsil_field *epsil_idl_field_find(const epsil_type_info *type, const char *name)
{
    for (size_t i = 0; type && i < type->n_fields; i++)
        if (strcmp(type->fields[i].name, name) == 0)
            return &type->fields[i];
    return NULL;
}
'''


def write_header(path, files, structs, topics):
    out = ['/* Generated by idl/gen_fields.py from %s: do not edit. */' % ', '.join(files),
           '#ifndef EPSIL_IDL_FIELDS_H', '#define EPSIL_IDL_FIELDS_H', '', HEADER_TYPES,
           '/* The topics, in the order of the cycle (the IDL files as idl/meson.build lists them). */',
           'enum epsil_idl_topic {']
    out += ['    EPSIL_IDL_%s,' % upper_snake(s['name']) for s in topics]
    out += ['    EPSIL_IDL_NTOPICS', '};', '', '#define EPSIL_IDL_NTYPES %d' % len(structs), HEADER_API,
            '#endif', '']
    open(path, 'w', encoding='utf-8').write('\n'.join(out))


def write_source(path, header, files, structs, topics):
    out = ['/* Generated by idl/gen_fields.py from %s: do not edit. */' % ', '.join(files),
           '#include "%s"' % os.path.basename(header), '', '#include <string.h>', '']
    out += ['#include "%s.h"' % os.path.splitext(f)[0] for f in files]
    for s in structs:
        out += ['', 'static const epsil_field epsil_idl_fields_%s[] = {' % s['name']]
        out += [member_row(s, m) for m in s['members']]
        out.append('};')
    out += ['', 'const epsil_type_info epsil_idl_types[EPSIL_IDL_NTYPES] = {']
    for s in structs:
        out.append('    { "%s", sizeof(%s), %s, %s, %s, epsil_idl_fields_%s, %d, "%s", "%s", "%s" },'
                   % (s['name'], s['ctype'], offset_of(s, 'seq'), offset_of(s, 't_source_ns'), s['key'],
                      s['name'], len(s['members']), s['module'], s['ctype'], s['file']))
    out += ['};', '', 'static const epsil_type_info *const topics[EPSIL_IDL_NTOPICS] = {']
    out += ['    [EPSIL_IDL_%s] = &epsil_idl_types[%d],' % (upper_snake(s['name']), structs.index(s))
            for s in topics]
    out += ['};', SOURCE_API]
    open(path, 'w', encoding='utf-8').write('\n'.join(out))


def main(argv):
    if len(argv) < 4:
        sys.stderr.write('usage: gen_fields.py OUT.h OUT.c FILE.idl...\n')
        return 2
    header, source, idls = argv[1], argv[2], argv[3:]
    consts, structs = {}, []
    try:
        for path in idls:
            structs += Parser(path, consts).parse()
        topics = resolve(structs)
    except IdlError as e:
        sys.stderr.write('gen_fields.py: %s\n' % e)
        return 1
    files = [os.path.basename(p) for p in idls]
    write_header(header, files, structs, topics)
    write_source(source, header, files, structs, topics)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
