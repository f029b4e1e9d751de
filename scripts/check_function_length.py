#!/usr/bin/env python3
"""Lists C++ functions longer than --max lines (default 80) and fails on any that
the allow-list does not excuse.

    check_function_length.py [--root DIR] [--max N] [--allow FILE] [--list] [FOLDER...]

FOLDERs are relative to --root (default: the checkout this script is in); without
any, core/ drivers/ pipeline/ protocol/ and daemon/ (where present) are checked. A function's
length is counted from the line of its body's opening brace to the line of its
closing brace. The scanner is a small tokenizer, not a compiler: it drops comments,
string and character literals (raw strings too) and preprocessor lines, then follows
braces, so multi-line signatures, constructor initializer lists, lambdas (counted in
the function around them) and member functions defined inside a class are handled.

The allow-list has one line per excused function: `PATH QUALIFIED_NAME LINES`, `#`
comments (a function moved to another file still matches its line by name). An
excused function fails again when it grows past the LINES it was listed with; a
listed function now short enough is reported as one to remove.
"""
import argparse
import os
import re
import sys

SOURCE_EXTS = (".cpp", ".cc", ".cxx", ".h", ".hpp", ".hh")
DEFAULT_FOLDERS = ("core", "drivers", "pipeline", "protocol", "daemon")
# Words that may stand between a function's ')' and its body.
QUALIFIERS = {"const", "volatile", "noexcept", "override", "final", "mutable", "try", "&", "&&",
              "constexpr", "consteval"}
SCOPE_KEYWORDS = {"class", "struct", "union", "enum"}

TOKEN_RE = re.compile(r"""
    (?P<ws>[ \t\r\f\v]+) |
    (?P<nl>\n) |
    (?P<line_comment>//[^\n]*) |
    (?P<block_comment>/\*.*?\*/) |
    (?P<raw>(?:u8|[uUL])?R"(?P<delim>[^()\\ \t\n]{0,16})\() |
    (?P<string>(?:u8|[uUL])?"(?:\\.|[^"\\\n])*") |
    (?P<char>(?:u8|[uUL])?'(?:\\.|[^'\\\n])+') |
    (?P<ident>[A-Za-z_]\w*) |
    (?P<number>\.?\d(?:[\w.']|[eEpP][+-])*) |
    (?P<op>::|->|&&|\|\||<<=|>>=|[-+*/%&|^!=<>]=|\+\+|--|\S)
""", re.VERBOSE | re.DOTALL)


def tokenize(text):
    """(kind, value, line) for identifiers, numbers, operators and punctuation."""
    tokens = []
    line = 1
    pos = 0
    at_line_start = True
    n = len(text)
    while pos < n:
        if at_line_start:
            # A preprocessor line, with its backslash continuations.
            m = re.match(r"[ \t]*#(?:[^\n\\]|\\.)*", text[pos:], re.DOTALL)
            if m:
                line += m.group(0).count("\n")
                pos += m.end()
                continue
        m = TOKEN_RE.match(text, pos)
        if not m:  # a stray character the tokenizer does not know (e.g. a lone backslash)
            pos += 1
            continue
        kind = m.lastgroup if m.lastgroup != "delim" else "raw"
        if m.group("raw") is not None:
            kind = "raw"
        value = m.group(0)
        if kind == "raw":
            end = text.find(")" + m.group("delim") + '"', m.end())
            end = n if end < 0 else end + len(m.group("delim")) + 2
            value = text[pos:end]
            pos = end
        else:
            pos = m.end()
        at_line_start = kind == "nl" or (at_line_start and kind == "ws")
        if kind in ("string", "char", "raw"):
            tokens.append(("literal", "", line))
        elif kind in ("ident", "number", "op"):
            tokens.append((kind, value, line))
        line += value.count("\n")
    return tokens


def matching(tokens, i, open_tok, close_tok):
    """Index of the token that closes tokens[i] (an open_tok), or len(tokens)."""
    depth = 0
    for j in range(i, len(tokens)):
        v = tokens[j][1]
        if v == open_tok:
            depth += 1
        elif v == close_tok:
            depth -= 1
            if depth == 0:
                return j
    return len(tokens)


def strip_template_prefix(stmt):
    """The statement without leading `template <...>` clauses."""
    while stmt and stmt[0][1] == "template" and len(stmt) > 1 and stmt[1][1] == "<":
        depth = 0
        for j in range(1, len(stmt)):
            if stmt[j][1] == "<":
                depth += 1
            elif stmt[j][1] == ">":
                depth -= 1
                if depth == 0:
                    stmt = stmt[j + 1:]
                    break
            elif stmt[j][1] == ">>":
                depth -= 2
                if depth <= 0:
                    stmt = stmt[j + 1:]
                    break
        else:
            return stmt
    return stmt


def top_level(stmt):
    """(index, token) pairs of stmt outside () and [] (an opening one itself included)."""
    depth = 0
    for k, t in enumerate(stmt):
        v = t[1]
        if depth == 0 and v not in (")", "]"):
            yield k, t
        if v in ("(", "["):
            depth += 1
        elif v in (")", "]"):
            depth -= 1


def function_name(stmt):
    """The declared name of a function statement: the tokens before its parameter list."""
    for k, t in top_level(stmt):
        if t[1] == "operator":
            # operator() / operator== / operator new: the name runs to the next '('.
            rest = [x[1] for x in stmt[k + 1:k + 4]]
            if rest[:2] == ["(", ")"]:
                op = "()"
            else:
                op = ""
                for x in rest:
                    if x == "(":
                        break
                    op += x
            scope = name_before(stmt, k - 1) + "::" if k > 0 and stmt[k - 1][1] == "::" else ""
            return scope + "operator" + op
        if t[1] == "(":
            return name_before(stmt, k) or "?"
    return "?"


def name_before(stmt, k):
    """The (qualified) identifier ending just before stmt[k]."""
    parts = []
    j = k - 1
    while j >= 0:
        v = stmt[j][1]
        if stmt[j][0] == "ident" or v == "~":
            parts.insert(0, v)
            j -= 1
            if j >= 0 and stmt[j][1] == "::":
                parts.insert(0, "::")
                j -= 1
                continue
            if j >= 0 and stmt[j][1] == "~":
                continue
            break
        if v == ">":  # Foo<T>::bar: skip the template arguments
            depth = 0
            while j >= 0:
                if stmt[j][1] == ">":
                    depth += 1
                elif stmt[j][1] == "<":
                    depth -= 1
                    if depth == 0:
                        break
                j -= 1
            j -= 1
            continue
        break
    return "".join(parts)


def has_top_level(stmt, value):
    return any(t[1] == value for _, t in top_level(stmt))


def initializer_list_start(stmt):
    """Index of the ':' that starts a constructor's initializer list, or None."""
    seen_params = False
    depth = 0
    for k, t in enumerate(stmt):
        v = t[1]
        if v == "(":
            depth += 1
        elif v == ")":
            depth -= 1
            if depth == 0:
                seen_params = True
        elif v == ":" and depth == 0 and seen_params:
            return k
    return None


def scan(tokens):
    """Yields (qualified name, first line, last line) of every function body."""
    scopes = []  # class names (None for namespaces and other non-class scopes)
    stmt = []
    i = 0
    n = len(tokens)
    while i < n:
        kind, v, line = tokens[i]
        if v in (";",):
            stmt = []
            i += 1
            continue
        if v == ":" and len(stmt) == 1 and stmt[0][1] in ("public", "private", "protected"):
            stmt = []
            i += 1
            continue
        if v == "}":
            if scopes:
                scopes.pop()
            stmt = []
            i += 1
            continue
        if v != "{":
            stmt.append(tokens[i])
            i += 1
            continue
        # An opening brace at namespace or class scope: what does it open?
        body = strip_template_prefix(stmt)
        first = body[0][1] if body else ""
        if first in ("namespace", "extern") or not body:
            scopes.append(None)
            stmt = []
            i += 1
            continue
        if first in SCOPE_KEYWORDS or (first == "typedef" and len(body) > 1 and body[1][1] in SCOPE_KEYWORDS):
            idents = [t[1] for t in body if t[0] == "ident" and t[1] not in SCOPE_KEYWORDS
                      and t[1] not in ("typedef", "final", "public", "private", "protected", "virtual", "alignas")]
            is_enum = first == "enum" or (len(body) > 1 and body[1][1] == "enum")
            if is_enum:  # an enum's body holds no functions
                end = matching(tokens, i, "{", "}")
                stmt = body + [("op", "{}", line)]
                i = end + 1
                continue
            colon = next((k for k, t in enumerate(body) if t[1] == ":"), len(body))
            names = [t[1] for t in body[:colon] if t[0] == "ident" and t[1] in idents]
            scopes.append(names[-1] if names else None)
            stmt = []
            i += 1
            continue
        is_function = has_top_level(body, "(") and not (
            has_top_level(body, "=") and not any(t[1] == "operator" for t in body))
        init = initializer_list_start(body) if is_function else None
        prev = stmt[-1] if stmt else None
        if is_function and init is not None and prev is not None and \
                (prev[0] == "ident" and prev[1] not in QUALIFIERS or prev[1] == ">"):
            # A member's brace initializer in a constructor's initializer list.
            end = matching(tokens, i, "{", "}")
            stmt.append(("op", "{}", line))
            i = end + 1
            continue
        end = matching(tokens, i, "{", "}")
        if is_function:
            name = function_name(body)
            klass = [s for s in scopes if s]
            if klass and "::" not in name:
                name = "::".join(klass) + "::" + name
            last = tokens[end][2] if end < n else tokens[-1][2]
            yield name, line, last
        # A function body, or an initializer (`= {...}`, a data member's `{}`): skipped whole.
        stmt = [] if is_function else stmt + [("op", "{}", line)]
        i = end + 1


def functions_in(path):
    with open(path, encoding="utf-8", errors="replace") as f:
        text = f.read()
    return list(scan(tokenize(text)))


def load_allow_list(path):
    allowed = {}
    if not path:
        return allowed
    with open(path, encoding="utf-8") as f:
        for number, raw in enumerate(f, 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            fields = line.split()
            if len(fields) != 3 or not fields[2].isdigit():
                sys.exit(f"{path}:{number}: expected 'PATH QUALIFIED_NAME LINES', got: {raw.strip()}")
            allowed[(fields[0], fields[1])] = int(fields[2])
    return allowed


def source_files(root, folders):
    for folder in folders:
        top = os.path.join(root, folder)
        if not os.path.isdir(top):
            continue
        for dirpath, dirnames, filenames in os.walk(top):
            dirnames.sort()
            for name in sorted(filenames):
                if name.endswith(SOURCE_EXTS):
                    yield os.path.relpath(os.path.join(dirpath, name), root)


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=os.path.dirname(here))
    ap.add_argument("--max", type=int, default=80)
    ap.add_argument("--allow", help="allow-list file (PATH QUALIFIED_NAME LINES per line)")
    ap.add_argument("--list", action="store_true", help="print every long function as an allow-list line")
    ap.add_argument("folders", nargs="*")
    args = ap.parse_args()
    folders = args.folders or [f for f in DEFAULT_FOLDERS if os.path.isdir(os.path.join(args.root, f))]
    allowed = load_allow_list(args.allow)

    long_ones = []
    for rel in source_files(args.root, folders):
        for name, first, last in functions_in(os.path.join(args.root, rel)):
            length = last - first + 1
            if length > args.max:
                long_ones.append((rel, name, first, length))
    if args.list:
        for rel, name, _, length in long_ones:
            print(f"{rel} {name} {length}")
        return 0

    failures = 0
    seen = set()
    for rel, name, first, length in long_ones:
        key = (rel, name)
        if key not in allowed:  # moved to another file: the name alone, when it is listed once
            moved = [k for k in allowed if k[1] == name and k not in seen]
            key = moved[0] if len(moved) == 1 else key
        seen.add(key)
        limit = allowed.get(key)
        if limit is None:
            print(f"{rel}:{first}: {name} is {length} lines (at most {args.max})")
            failures += 1
        elif length > limit:
            print(f"{rel}:{first}: {name} is {length} lines, more than the {limit} it is allowed")
            failures += 1
        else:
            print(f"{rel}:{first}: {name} is {length} lines (allowed for now: split it)")
    for key in sorted(set(allowed) - seen):
        print(f"{key[0]}: {key[1]} is no longer over {args.max} lines (or gone): remove it from the allow-list")
    print(f"{len(long_ones)} functions over {args.max} lines in {', '.join(folders)}; "
          f"{len(long_ones) - failures} allowed, {failures} not")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
