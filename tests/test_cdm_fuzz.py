"""Fuzz: mutated bytes of valid CDMs (bit flips, truncations, insertions, deleted/duplicated lines)
fed to the readers. Only CdmError may escape; and the builder's inline path must give the same
outcome (model, or error text, and warnings) as its reference path."""

import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmm.cdm import parse_cdm, to_kvn, to_xml
from rmm.cdm.builder import build
from rmm.cdm.kvn import lex_kvn
from rmm.cdm.xml import lex_xml
from rmm.errors import CdmError
from support.cdm_paths import SAMPLES, SKELETON_KVN, SKELETON_XML

SEEDS = [SKELETON_KVN.read_bytes(), SKELETON_XML.read_bytes()]
if SAMPLES.is_dir():
    for p in sorted(SAMPLES.glob("*.cdm"))[::6]:
        SEEDS.append(p.read_bytes())
SEEDS.append(to_xml(parse_cdm(SEEDS[0]).cdm).encode())
for p in sorted((SKELETON_KVN.parents[3] / "fixtures" / "cdm").glob("cdm2_*"))[:2]:
    SEEDS.append(p.read_bytes())  # the scenario generator's CDM 2.0 fixtures, when present
SPECIAL = [b"=", b"[", b"]", b"\n", b"\r\n", b"<", b">", b"&", b"\x00", b"\xff", b"NaN", b"inf",
           b"COMMENT ", b"OBJECT = OBJECT2\n", b"<!DOCTYPE x>", b"]]>", b"&amp;", b"1e999",
           b"-", b"_", b"\xef\xbb\xbf", b"</segment>", b"<segment>", b"units=\"km\"", b" "]


def mutate(rnd: random.Random, data: bytes) -> bytes:
    b = bytearray(data)
    for _ in range(rnd.randint(1, 4)):
        op = rnd.randrange(6)
        if not b:
            b += rnd.choice(SPECIAL)
            continue
        i = rnd.randrange(len(b))
        if op == 0:
            b[i] ^= 1 << rnd.randrange(8)
        elif op == 1:
            del b[i:]
        elif op == 2:
            b[i:i] = rnd.choice(SPECIAL)
        elif op == 3:
            b[i:i] = bytes(rnd.randrange(256) for _ in range(rnd.randint(1, 8)))
        else:
            lines = bytes(b).split(b"\n")
            j = rnd.randrange(len(lines))
            if op == 4:
                del lines[j]
            else:
                lines.insert(j, lines[rnd.randrange(len(lines))])
            b = bytearray(b"\n".join(lines))
    return bytes(b)


def outcome(data: bytes, lenient: bool, inline: bool):
    """('ok', model, warnings) or ('error', message, warnings); any other exception propagates."""
    warnings: list[str] = []
    try:
        text = data
        if data[:3] == b"\xef\xbb\xbf":
            text = data[3:]
        parse_cdm(data, name="f", lenient=lenient)  # the public path must only raise CdmError
        if text.lstrip()[:1] == b"<":
            tokens, xml = lex_xml(text, "f"), True
        else:
            tokens, xml = lex_kvn(text.decode(), "f"), False
        cdm = build(tokens, name="f", lenient=lenient, warnings=warnings, xml=xml, inline=inline)
        return ("ok", cdm, warnings)
    except CdmError as exc:
        return ("error", str(exc), warnings)


def check(data: bytes) -> None:
    for lenient in (False, True):
        a = outcome(data, lenient, True)
        b = outcome(data, lenient, False)
        assert a[0] == b[0] and a[1] == b[1] and a[2] == b[2], (a[1], b[1])
        if a[0] == "ok":  # whatever is accepted must also survive both writers
            cdm = a[1]
            assert parse_cdm(to_kvn(cdm).encode(), lenient=lenient).cdm == cdm
            assert parse_cdm(to_xml(cdm).encode(), lenient=lenient).cdm == cdm


@pytest.mark.parametrize("seed", range(8))
def test_random_mutations_raise_only_cdm_error(seed):
    rnd = random.Random(seed)
    for _ in range(150):
        check(mutate(rnd, rnd.choice(SEEDS)))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(SEEDS), st.integers(0, 10**9), st.binary(max_size=16))
def test_hypothesis_mutations(seed, where, junk):
    i = where % (len(seed) + 1)
    check(seed[:i] + junk + seed[i:])
    check(seed[:i])


@given(st.binary(max_size=300))
@settings(max_examples=200, deadline=None)
def test_arbitrary_bytes(data):
    check(data)
