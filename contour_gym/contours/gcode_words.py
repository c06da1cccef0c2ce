"""Tokenising one G-code line into words, as LinuxCNC's reader does: comments ``( ... )`` and
``; ...`` are removed, then every space and tab outside them (so ``Z -110`` is Z-110, ``G 1``
is G1 and ``X1 0`` is X10), and what is left must be letter-number words. Letters are
case-insensitive. O-words (subroutines, ``o100 sub``, ``o<name> call``), ``#`` parameters and
``[ ]`` expressions are refused by name. Every problem is ``ValueError("line N: ...")``."""
from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = ["Word", "fail", "line_words", "UNSIGNED_INT"]


@dataclass(frozen=True)
class Word:
    """One word: its letter (upper case), its text as written (whitespace removed, for
    messages), its value, and for G and M words the canonical code ("G1", "G91.1", "M30")."""

    letter: str
    text: str
    value: float
    code: str = ""


# ASCII only: Python's \d would also take e.g. Arabic-Indic digits, which float() accepts.
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)", re.ASCII)
_G_NUMBER = re.compile(r"(\d+)(?:\.(\d))?", re.ASCII)
UNSIGNED_INT = re.compile(r"\d+", re.ASCII)
_WORD = re.compile(r"([A-Za-z])([^A-Za-z]*)", re.ASCII)  # a letter, all up to the next one
_BLANKS = re.compile(r"[ \t\f\v]+")


def fail(line: int, message: str) -> ValueError:
    return ValueError(f"line {line}: {message}")


def _strip_comments(text: str, line: int) -> str:
    """Remove '( ... )' and '; ...' comments; nested or unbalanced parentheses are errors."""
    out: list[str] = []
    in_comment = False
    for ch in text:
        if in_comment:
            if ch == "(":
                raise fail(line, "nested '(' inside a comment")
            in_comment = ch != ")"
        elif ch == "(":
            in_comment = True
        elif ch == ")":
            raise fail(line, "')' without '('")
        elif ch == ";":
            break
        else:
            out.append(ch)
    if in_comment:
        raise fail(line, "comment '(' is not closed on its line")
    return "".join(out)


def _code_of(letter: str, raw: str, line: int) -> str:
    """Canonical G/M code: G01 -> G1, G91.1 stays, G1.0 -> G1; M codes are integers."""
    m = (_G_NUMBER if letter == "G" else UNSIGNED_INT).fullmatch(raw)
    if m is None:
        form = "digits with at most one decimal digit, e.g. G1 or G91.1" if letter == "G" else "an unsigned integer"
        raise fail(line, f"{letter}{raw}: malformed number {raw!r} after {letter} (a {letter} code is {form})"
                   if raw else f"{letter} has no number after it (a {letter} code is {form})")
    number = str(int(m.group(1) if letter == "G" else m.group(0)))
    if letter == "G" and m.group(2) not in (None, "0"):
        number += "." + m.group(2)
    return letter + number


def _refuse_programming(code: str, line: int) -> None:
    """LinuxCNC's programming features (not moves) are refused by name, before any word is read."""
    if code[:1] in "oO" and code[1:2] and (code[1:2] in "<" or code[1:2].isdigit()):
        raise fail(line, f"O-word subroutines are not supported ({code[:24]!r}): give the program with its "
                         "subroutines expanded, as plain moves")
    if "#" in code:
        raise fail(line, "# parameters are not supported (a '#' names a numbered or named parameter): give "
                         "every value as a number")
    if "[" in code or "]" in code:
        raise fail(line, "expressions in [ ] are not supported: give every value as a number")


def line_words(raw: str, line: int) -> list[Word]:
    """The words of one source line (none for a blank line, a comment or a '%' tape mark)."""
    code = _BLANKS.sub("", _strip_comments(raw, line))
    if code in ("", "%"):  # '%' alone on its line: tape start/end
        return []
    _refuse_programming(code, line)
    words: list[Word] = []
    pos = 0
    while pos < len(code):
        m = _WORD.match(code, pos)
        if m is None:
            raise fail(line, f"unexpected {code[pos]!r} (a number needs a letter before it)")
        letter, raw_number = m.group(1).upper(), m.group(2)
        if letter in "GM":
            words.append(Word(letter, letter + raw_number, 0.0, _code_of(letter, raw_number, line)))
        elif _NUMBER.fullmatch(raw_number):
            words.append(Word(letter, letter + raw_number, float(raw_number)))
        elif raw_number:
            raise fail(line, f"{letter}{raw_number}: malformed number {raw_number!r} after {letter} (a number is "
                             "an optional sign, digits and at most one '.', e.g. -1.5)")
        else:
            raise fail(line, f"{letter} has no number after it (a word is a letter and a number, e.g. {letter}-1.5)")
        pos = m.end()
    return words
