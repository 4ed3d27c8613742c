//! Reading an `.osim` document's elements: child lookup, numbers, flags, component paths,
//! and errors that name the element and its line.

use super::super::error::{err, LoadError, LoadErrorKind};
use roxmltree::{Document, Node};
use std::path::Path;

/// A parsed `.osim` and the file it came from (for messages).
pub(super) struct Doc<'a, 'input> {
    /// The XML document.
    pub(super) doc: &'a Document<'input>,
    /// The `.osim` file.
    pub(super) path: &'a Path,
}

impl<'a, 'input> Doc<'a, 'input> {
    /// The 1-based line where `node` starts.
    pub(super) fn line(&self, node: Node<'_, '_>) -> u32 {
        self.doc.text_pos_at(node.range().start).row
    }

    /// The error `detail` at `node`.
    pub(super) fn fail(&self, node: Node<'_, '_>, detail: impl Into<String>) -> LoadError {
        err(
            self.path,
            LoadErrorKind::Osim {
                element: describe(node),
                line: self.line(node),
                detail: detail.into(),
            },
        )
    }

    /// The text of the child element `tag` of `node`, trimmed (`None` when absent).
    pub(super) fn text(&self, node: Node<'a, 'input>, tag: &str) -> Option<&'a str> {
        child(node, tag).map(|c| c.text().unwrap_or("").trim())
    }

    /// The `n` finite numbers of the child element `tag` of `node` (`default` when the
    /// element is absent, an error when it is absent and there is no default).
    pub(super) fn numbers(
        &self,
        node: Node<'a, 'input>,
        tag: &str,
        n: usize,
        default: Option<&[f64]>,
    ) -> Result<Vec<f64>, LoadError> {
        let Some(c) = child(node, tag) else {
            return default
                .map(<[f64]>::to_vec)
                .ok_or_else(|| self.fail(node, format!("has no <{tag}>")));
        };
        let text = c.text().unwrap_or("");
        let v: Vec<f64> = text
            .split_whitespace()
            .map(str::parse::<f64>)
            .collect::<Result<_, _>>()
            .map_err(|_| self.fail(c, format!("expected {n} numbers, got \"{}\"", text.trim())))?;
        if v.len() != n || v.iter().any(|x| !x.is_finite()) {
            return Err(self.fail(
                c,
                format!("expected {n} finite numbers, got \"{}\"", text.trim()),
            ));
        }
        Ok(v)
    }

    /// One number of the child element `tag` (`default` when absent).
    pub(super) fn number(
        &self,
        node: Node<'a, 'input>,
        tag: &str,
        default: Option<f64>,
    ) -> Result<f64, LoadError> {
        let d = default.map(|d| [d]);
        Ok(self.numbers(node, tag, 1, d.as_ref().map(|d| &d[..]))?[0])
    }

    /// The flag of the child element `tag` (`true`/`false`; `false` when absent).
    pub(super) fn flag(&self, node: Node<'a, 'input>, tag: &str) -> Result<bool, LoadError> {
        match self.text(node, tag) {
            None | Some("false") | Some("") => Ok(false),
            Some("true") => Ok(true),
            Some(t) => Err(self.fail(
                child(node, tag).unwrap_or(node),
                format!("expected true or false, got \"{t}\""),
            )),
        }
    }

    /// The `name` attribute of `node`, required.
    pub(super) fn name(&self, node: Node<'a, 'input>) -> Result<&'a str, LoadError> {
        node.attribute("name")
            .filter(|n| !n.is_empty())
            .ok_or_else(|| self.fail(node, "has no name attribute"))
    }
}

/// `<Tag name="name">` (or `<tag>`) for messages, followed by `of` the component path of its
/// nearest named ancestor unless that is a set: `<socket_parent_frame> of /jointset/pin2`,
/// `<SimmSpline name="function"> of /jointset/knee/rotation1`, `<PinJoint name="pin2">`.
pub(super) fn describe(node: Node<'_, '_>) -> String {
    let own = match node.attribute("name") {
        Some(name) => format!("<{} name=\"{name}\">", node.tag_name().name()),
        None => format!("<{}>", node.tag_name().name()),
    };
    let owner = node
        .ancestors()
        .skip(1)
        .find(|a| a.is_element() && a.attribute("name").is_some());
    match owner {
        Some(a) if !a.tag_name().name().ends_with("Set") && a.tag_name().name() != "Model" => {
            format!("{own} of {}", component_path(a))
        }
        _ => own,
    }
}

/// The first child element of `node` with tag `tag`.
pub(super) fn child<'a, 'input>(node: Node<'a, 'input>, tag: &str) -> Option<Node<'a, 'input>> {
    node.children()
        .find(|c| c.is_element() && c.tag_name().name() == tag)
}

/// The child elements of `node`.
pub(super) fn elements<'a, 'input>(
    node: Node<'a, 'input>,
) -> impl Iterator<Item = Node<'a, 'input>> {
    node.children().filter(|c| c.is_element())
}

/// The elements of the `<objects>` list of the set `node` (a `<BodySet>`, `<JointSet>`, ..).
pub(super) fn objects<'a, 'input>(node: Node<'a, 'input>) -> Vec<Node<'a, 'input>> {
    child(node, "objects").map_or_else(Vec::new, |o| elements(o).collect())
}

/// The component path of `node` inside the model: the names of its named ancestors below
/// `<Model>` and its own, e.g. `/bodyset/upper/upper_imu` (list properties such as
/// `<objects>`, `<components>` and `<frames>` carry no name and add nothing).
pub(super) fn component_path(node: Node<'_, '_>) -> String {
    let mut parts: Vec<&str> = node
        .ancestors()
        .take_while(|a| a.tag_name().name() != "Model")
        .filter(|a| a.is_element())
        .filter_map(|a| a.attribute("name"))
        .collect();
    parts.reverse();
    format!("/{}", parts.join("/"))
}

/// The absolute path that `path` (a socket's value) names, read relative to the component
/// at `from` (`..` is the owner of `from`).
pub(super) fn resolve_path(from: &str, path: &str) -> String {
    let mut parts: Vec<&str> = if path.starts_with('/') {
        Vec::new()
    } else {
        from.split('/').filter(|p| !p.is_empty()).collect()
    };
    for seg in path.split('/').filter(|p| !p.is_empty() && *p != ".") {
        if seg == ".." {
            parts.pop();
        } else {
            parts.push(seg);
        }
    }
    format!("/{}", parts.join("/"))
}

#[cfg(test)]
mod tests {
    use super::resolve_path;

    #[test]
    fn socket_paths_resolve_like_opensim() {
        assert_eq!(
            resolve_path("/jointset/j1", "upper_offset"),
            "/jointset/j1/upper_offset"
        );
        assert_eq!(
            resolve_path("/jointset/j1", "/bodyset/rod1"),
            "/bodyset/rod1"
        );
        assert_eq!(
            resolve_path("/bodyset/upper/upper_imu", ".."),
            "/bodyset/upper"
        );
        assert_eq!(resolve_path("/jointset/j1", "../../ground"), "/ground");
    }
}
