//! The dotted field name at a byte offset of a scene file (`collider[0].friction`), so that a
//! TOML type error names the field as the scene's own checks do.

/// The field at byte `offset` of `src`: the table the line sits in (with the index of an
/// array of tables, `[[body]]` -> `body[2]`) and the key the offset belongs to (the inner key
/// of an inline table when the offset lies inside one). `None` outside any key.
pub(crate) fn field_at(src: &str, offset: usize) -> Option<String> {
    let offset = offset.min(src.len());
    let start = src[..offset].rfind('\n').map_or(0, |i| i + 1);
    let end = src[offset..].find('\n').map_or(src.len(), |i| offset + i);
    let line = &src[start..end];
    let table = table_at(&src[..start]);
    let trimmed = line.trim_start();
    if trimmed.starts_with('[') {
        return header(trimmed).map(|h| indexed(&src[..start], &h, trimmed.starts_with("[[")));
    }
    let upto = &line[..offset - start];
    // An offset on a key itself (an unknown key) names that key.
    let keys = match keys_in(upto) {
        k if k.is_empty() => keys_in(line).into_iter().take(1).collect(),
        k => k,
    };
    let outer = keys.first()?.clone();
    let key = match keys.last() {
        Some(inner) if keys.len() > 1 && upto.contains('{') => format!("{outer}.{inner}"),
        _ => outer,
    };
    Some(match table {
        Some(t) => format!("{t}.{key}"),
        None => key,
    })
}

/// The name inside a `[name]` or `[[name]]` header.
fn header(line: &str) -> Option<String> {
    let inner = line.trim_start_matches('[');
    let name = inner.split(']').next()?.trim();
    (!name.is_empty()).then(|| name.to_string())
}

/// `name` with the index of its array of tables: `body.material` after the third `[[body]]`
/// is `body[2].material`; `is_array` for a `[[name]]` header itself.
fn indexed(before: &str, name: &str, is_array: bool) -> String {
    let (head, rest) = name.split_once('.').unwrap_or((name, ""));
    let count = before
        .lines()
        .filter(|l| {
            l.trim_start().starts_with("[[") && header(l.trim_start()).as_deref() == Some(head)
        })
        .count();
    let count = if is_array && rest.is_empty() {
        count + 1
    } else {
        count
    };
    if count == 0 {
        return name.to_string();
    }
    let mut out = format!("{head}[{}]", count - 1);
    if !rest.is_empty() {
        out.push('.');
        out.push_str(rest);
    }
    out
}

/// The table the text `before` ends in.
fn table_at(before: &str) -> Option<String> {
    let last = before
        .lines()
        .rev()
        .map(str::trim_start)
        .find(|l| l.starts_with('['))?;
    let name = header(last)?;
    let above = &before[..before.rfind(last).unwrap_or(0)];
    Some(indexed(above, &name, last.starts_with("[[")))
}

/// The keys (`key =`) in a line, in order, outside strings.
fn keys_in(line: &str) -> Vec<String> {
    let mut keys = Vec::new();
    let mut word = String::new();
    let mut in_string = false;
    for c in line.chars() {
        if c == '"' {
            in_string = !in_string;
            word.clear();
            continue;
        }
        if in_string {
            continue;
        }
        if c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.' {
            word.push(c);
        } else if c == '=' {
            if !word.is_empty() {
                keys.push(std::mem::take(&mut word));
            }
        } else if !c.is_whitespace() {
            word.clear();
        }
    }
    keys
}

#[cfg(test)]
mod tests {
    use super::field_at;

    const SRC: &str = "dim = 3\n[domain]\ndx = []\n[[body]]\nname = \"a\"\n[[body]]\n\
                       shape = { type = \"box\", min = \"x\" }\n[body.material]\n\
                       density = true\n[[collider]]\nfriction = []\n";

    fn at(needle: &str) -> Option<String> {
        field_at(SRC, SRC.find(needle).unwrap())
    }

    #[test]
    fn type_errors_name_the_dotted_field_with_array_indices() {
        assert_eq!(at("3").as_deref(), Some("dim"));
        assert_eq!(at("[]").as_deref(), Some("domain.dx"));
        assert_eq!(at("\"x\"").as_deref(), Some("body[1].shape.min"));
        assert_eq!(at("true").as_deref(), Some("body[1].material.density"));
        assert_eq!(at("friction").as_deref(), Some("collider[0].friction"));
        assert_eq!(at("[body.material]").as_deref(), Some("body[1].material"));
        assert_eq!(at("[[collider]]").as_deref(), Some("collider[0]"));
    }
}
