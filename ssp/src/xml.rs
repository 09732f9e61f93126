//! roxmltree helpers shared by the SSD, SSV and SSM readers: namespaced child lookup, required
//! attributes and positions for messages.

use roxmltree::Node;

use crate::{Location, SspError};

pub(crate) const SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
pub(crate) const SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
pub(crate) const SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
pub(crate) const SSM: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping";

/// One parsed XML file of the package and the name it has in messages.
#[derive(Clone, Copy)]
pub(crate) struct XmlFile<'a> {
    pub(crate) shown: &'a str,
    /// `SSD`, `SSV` or `SSM`, for schema messages.
    pub(crate) format: &'static str,
}

impl XmlFile<'_> {
    /// Boxed: it sits in most error variants, which stay small that way.
    pub(crate) fn at(&self, node: Node) -> Box<Location> {
        Box::new(Location {
            file: self.shown.to_string(),
            line: line(node),
            element: node.tag_name().name().to_string(),
        })
    }

    pub(crate) fn schema(&self, node: Node, reason: impl Into<String>) -> SspError {
        SspError::Schema {
            at: self.at(node),
            format: self.format,
            reason: reason.into(),
        }
    }

    pub(crate) fn unsupported(&self, node: Node, what: impl Into<String>) -> SspError {
        SspError::Unsupported {
            at: self.at(node),
            what: what.into(),
        }
    }

    pub(crate) fn required<'a>(&self, node: Node<'a, '_>, name: &str) -> Result<&'a str, SspError> {
        node.attribute(name)
            .ok_or_else(|| self.schema(node, format!("missing required attribute {name:?}")))
    }

    /// An optional `xs:double` attribute.
    pub(crate) fn double(&self, node: Node, name: &str) -> Result<Option<f64>, SspError> {
        node.attribute(name)
            .map(|text| {
                parse_double(text).ok_or_else(|| {
                    self.schema(node, format!("attribute {name}={text:?} is not a number"))
                })
            })
            .transpose()
    }

    /// Checks the root element's namespace and name, and its `version` (`1.x` or `2.0`).
    pub(crate) fn root<'a, 'input>(
        &self,
        document: &'a roxmltree::Document<'input>,
        namespace: &str,
        name: &str,
    ) -> Result<(Node<'a, 'input>, crate::SspVersion), SspError> {
        let root = document.root_element();
        let tag = root.tag_name();
        if tag.namespace() != Some(namespace) || tag.name() != name {
            return Err(self.schema(
                root,
                format!(
                    "the root element is {:?} in namespace {:?}; expected {name:?} in namespace {namespace:?}",
                    tag.name(),
                    tag.namespace().unwrap_or("")
                ),
            ));
        }
        Ok((root, self.version(root)?))
    }

    /// The `version` attribute of an SSD, SSV or SSM top-level element.
    pub(crate) fn version(&self, node: Node) -> Result<crate::SspVersion, SspError> {
        let version = self.required(node, "version")?;
        parse_version(version)
            .ok_or_else(|| self.schema(node, format!("version={version:?} is neither 1.0 nor 2.0")))
    }
}

/// The SSP 1.0 schema allows `1.<digits>` with an optional `-suffix`; SSP 2.0 allows `1.0`
/// and `2.0`.
fn parse_version(text: &str) -> Option<crate::SspVersion> {
    if text == "2.0" {
        return Some(crate::SspVersion::V2_0);
    }
    let minor = text.strip_prefix("1.")?;
    let digits = minor.split_once('-').map_or(minor, |(digits, _)| digits);
    (!digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()))
        .then_some(crate::SspVersion::V1_0)
}

/// `xs:double`, including its `INF`, `-INF` and `NaN` spellings.
pub(crate) fn parse_double(text: &str) -> Option<f64> {
    match text.trim() {
        "INF" | "+INF" => Some(f64::INFINITY),
        "-INF" => Some(f64::NEG_INFINITY),
        "NaN" => Some(f64::NAN),
        other if other.eq_ignore_ascii_case("inf") || other.eq_ignore_ascii_case("nan") => None,
        other => other.parse().ok(),
    }
}

pub(crate) fn line(node: Node) -> u32 {
    node.document().text_pos_at(node.range().start).row
}

pub(crate) fn children<'a, 'input: 'a>(
    node: Node<'a, 'input>,
    namespace: &'a str,
    name: &'a str,
) -> impl Iterator<Item = Node<'a, 'input>> + 'a {
    node.children()
        .filter(move |c| c.is_element() && c.tag_name().namespace() == Some(namespace))
        .filter(move |c| c.tag_name().name() == name)
}

pub(crate) fn child<'a, 'input: 'a>(
    node: Node<'a, 'input>,
    namespace: &'a str,
    name: &'a str,
) -> Option<Node<'a, 'input>> {
    children(node, namespace, name).next()
}

/// The `ssc:Annotation` elements of `node`'s `ssd:Annotations` with the given `type`.
pub(crate) fn annotations<'a, 'input: 'a>(
    node: Node<'a, 'input>,
    annotation_type: &'a str,
) -> impl Iterator<Item = Node<'a, 'input>> + 'a {
    children(node, SSD, "Annotations")
        .flat_map(|annotations| children(annotations, SSC, "Annotation"))
        .filter(move |a| a.attribute("type") == Some(annotation_type))
}

/// The first descendant of `node` with the given local name, in whatever namespace the tool
/// declared for its annotation.
pub(crate) fn descendant<'a, 'input>(
    node: Node<'a, 'input>,
    name: &str,
) -> Option<Node<'a, 'input>> {
    node.descendants()
        .find(|d| d.is_element() && d.tag_name().name() == name)
}
