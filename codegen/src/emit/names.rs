//! Identifiers of the generated code: type, module and `let` names.

/// A lower-case identifier from a URDF name (`Link-1` -> `link_1`).
pub(super) fn sanitize(s: &str) -> String {
    let mut o: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect();
    if o.is_empty() || o.starts_with(|c: char| c.is_ascii_digit()) {
        o.insert(0, '_');
    }
    o
}

/// `KukaIiwa7` -> `kuka_iiwa7`.
fn camel_to_snake(s: &str) -> String {
    let mut o = String::new();
    for (i, c) in s.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if i > 0 {
                o.push('_');
            }
            o.push(c.to_ascii_lowercase());
        } else {
            o.push(c);
        }
    }
    o
}

/// The Rust type name the generator uses for a model directory name: `kuka_iiwa7` ->
/// `KukaIiwa7`.
pub fn type_name_for(dir_name: &str) -> String {
    let mut o = String::new();
    let mut up = true;
    for c in dir_name.chars() {
        if c.is_ascii_alphanumeric() {
            if up {
                o.push(c.to_ascii_uppercase());
            } else {
                o.push(c);
            }
            up = false;
        } else {
            up = true;
        }
    }
    if o.is_empty() || o.starts_with(|c: char| c.is_ascii_digit()) {
        o.insert(0, 'M');
    }
    o
}

/// The module name the generated code is wrapped in for a type name: `KukaIiwa7` ->
/// `kuka_iiwa7`.
pub fn module_name_for(type_name: &str) -> String {
    camel_to_snake(type_name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_identifiers() {
        assert_eq!(type_name_for("kuka_iiwa7"), "KukaIiwa7");
        assert_eq!(module_name_for("KukaIiwa7"), "kuka_iiwa7");
        assert_eq!(sanitize("Link-1"), "link_1");
    }
}
