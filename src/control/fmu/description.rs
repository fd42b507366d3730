//! An FMU's `modelDescription.xml`, as much of it as gradbed uses (FMI 2.0 and 3.0):
//! the version and instantiation token, the co-simulation interface, the variables
//! (name, value reference, causality, variability, type, unit, whether an array) and
//! the unit definitions. Everything else the standard allows is skipped unread.
//!
//! What gradbed reads must be as the standard writes it; an error names the element,
//! the variable and the line (`modelDescription.xml line 12: <Float64 name="v">: ...`).

use std::collections::HashMap;

/// SI dimensions: exponents of kg, m, s, A, K, mol, cd, rad (FMI's `BaseUnit` order).
pub(super) type Dims = [i32; 8];

/// No dimension.
pub(super) const DIMLESS: Dims = [0; 8];

/// The `BaseUnit` attributes, in [`Dims`] order.
const BASE_UNIT_KEYS: [&str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];

/// A unit definition: SI value = factor * value + offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct UnitDef {
    pub dims: Dims,
    pub factor: f64,
    pub offset: f64,
}

/// A variable's type, as gradbed distinguishes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum VarType {
    /// FMI 2.0 Real, FMI 3.0 Float64.
    Real,
    /// FMI 2.0 Integer, FMI 3.0 Int32.
    Integer,
    /// Boolean.
    Boolean,
    /// Anything else (named in messages).
    Other(&'static str),
}

impl VarType {
    /// The type's name in FMI `version`.
    pub(super) fn show(self, version: u8) -> &'static str {
        match (self, version) {
            (VarType::Real, 2) => "Real",
            (VarType::Real, _) => "Float64",
            (VarType::Integer, 2) => "Integer",
            (VarType::Integer, _) => "Int32",
            (VarType::Boolean, _) => "Boolean",
            (VarType::Other(name), _) => name,
        }
    }
}

/// A model variable.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Variable {
    pub name: String,
    pub vr: u32,
    /// As written in the model description, or the standard's default (`local`).
    pub causality: String,
    /// As written, or the standard's default.
    pub variability: String,
    pub kind: VarType,
    /// The unit (its own or its declared type's), if declared.
    pub unit: Option<String>,
    /// An FMI 3.0 array variable (it has `<Dimension>` elements).
    pub is_array: bool,
}

/// The co-simulation interface.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct CoSimulation {
    /// The shared library's name, without its extension.
    pub model_identifier: String,
    /// `canBeInstantiatedOnlyOncePerProcess`.
    pub once_per_process: bool,
}

/// What gradbed reads from `modelDescription.xml`.
#[derive(Debug, Clone)]
pub(super) struct ModelDescription {
    /// 2 or 3.
    pub version: u8,
    /// FMI 2.0's `guid`, FMI 3.0's `instantiationToken`.
    pub token: String,
    /// `None` for an FMU without a `<CoSimulation>` interface.
    pub co_simulation: Option<CoSimulation>,
    /// The interfaces the file declares, in the standard's order (`ModelExchange`,
    /// `CoSimulation`, `ScheduledExecution`).
    pub interfaces: Vec<&'static str>,
    pub variables: Vec<Variable>,
    /// Unit name -> its definition (units without a `<BaseUnit>` are left out).
    pub units: HashMap<String, UnitDef>,
}

// ---------------------------------------------------------------------------------
// The XML, as a tree of elements.

#[derive(Debug)]
struct Element {
    name: String,
    attrs: Vec<(String, String)>,
    children: Vec<Element>,
    line: usize,
}

impl Element {
    fn attr(&self, key: &str) -> Option<&str> {
        self.attrs.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }

    /// `<Name name="...">`, for messages.
    fn shown(&self) -> String {
        match self.attr("name") {
            Some(n) => format!("<{} name=\"{n}\">", self.name),
            None => format!("<{}>", self.name),
        }
    }

    fn error(&self, message: impl std::fmt::Display) -> String {
        format!("modelDescription.xml line {}: {}: {message}", self.line, self.shown())
    }

    fn required(&self, key: &str) -> Result<&str, String> {
        self.attr(key)
            .ok_or_else(|| self.error(format!("no `{key}` attribute, which the standard requires")))
    }

    fn boolean(&self, key: &str) -> Result<bool, String> {
        match self.attr(key).map(str::trim) {
            None | Some("false") | Some("0") => Ok(false),
            Some("true") | Some("1") => Ok(true),
            Some(other) => Err(self.error(format!("{key}=\"{other}\" is not an xs:boolean (true or false)"))),
        }
    }
}

/// Resolves the five predefined entities and character references.
fn unescape(s: &str) -> Result<String, String> {
    if !s.contains('&') {
        return Ok(s.to_owned());
    }
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(at) = rest.find('&') {
        out.push_str(&rest[..at]);
        let tail = &rest[at + 1..];
        let end = tail.find(';').ok_or_else(|| format!("`&` without `;` in \"{s}\""))?;
        let entity = &tail[..end];
        let c = match entity {
            "lt" => '<',
            "gt" => '>',
            "quot" => '"',
            "apos" => '\'',
            "amp" => '&',
            _ => {
                let code = if let Some(hex) = entity.strip_prefix("#x") {
                    u32::from_str_radix(hex, 16).ok()
                } else if let Some(dec) = entity.strip_prefix('#') {
                    dec.parse().ok()
                } else {
                    None
                };
                code.and_then(char::from_u32)
                    .ok_or_else(|| format!("unknown entity `&{entity};` in \"{s}\""))?
            }
        };
        out.push(c);
        rest = &tail[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

/// The document's root element.
fn parse_tree(xml: &str) -> Result<Element, String> {
    let line_of = |pos: usize| {
        xml.as_bytes()[..pos.min(xml.len())]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1
    };
    let not_well_formed = |e: &dyn std::fmt::Display| format!("modelDescription.xml is not well-formed XML: {e}");
    let mut stack: Vec<Element> = Vec::new();
    let mut root: Option<Element> = None;
    for token in xmlparser::Tokenizer::from(xml) {
        let token = token.map_err(|e| not_well_formed(&e))?;
        match token {
            xmlparser::Token::ElementStart { local, span, .. } => {
                if root.is_some() {
                    return Err(not_well_formed(&format!(
                        "a second root element at line {}",
                        line_of(span.start())
                    )));
                }
                stack.push(Element {
                    name: local.as_str().to_owned(),
                    attrs: Vec::new(),
                    children: Vec::new(),
                    line: line_of(span.start()),
                });
            }
            xmlparser::Token::Attribute { local, value, span, .. } => {
                let value = unescape(value.as_str())
                    .map_err(|e| not_well_formed(&format!("line {}: {e}", line_of(span.start()))))?;
                if let Some(open) = stack.last_mut() {
                    open.attrs.push((local.as_str().to_owned(), value));
                }
            }
            xmlparser::Token::ElementEnd { end, span } => {
                let close = match end {
                    xmlparser::ElementEnd::Open => continue,
                    xmlparser::ElementEnd::Empty => None,
                    xmlparser::ElementEnd::Close(_, local) => Some(local.as_str()),
                };
                let Some(done) = stack.pop() else {
                    return Err(not_well_formed(&format!(
                        "a closing tag at line {} with none open",
                        line_of(span.start())
                    )));
                };
                if let Some(name) = close.filter(|n| *n != done.name) {
                    return Err(not_well_formed(&format!(
                        "line {}: </{name}> closes <{}> of line {}",
                        line_of(span.start()),
                        done.name,
                        done.line
                    )));
                }
                match stack.last_mut() {
                    Some(parent) => parent.children.push(done),
                    None => root = Some(done),
                }
            }
            _ => {}
        }
    }
    if let Some(open) = stack.last() {
        return Err(not_well_formed(&format!(
            "<{}> of line {} is never closed",
            open.name, open.line
        )));
    }
    root.ok_or_else(|| not_well_formed(&"no root element"))
}

// ---------------------------------------------------------------------------------
// The model description.

/// The interface elements of a model description (FMI 3.0's three; FMI 2.0 has the
/// first two).
const INTERFACES: [&str; 3] = ["ModelExchange", "CoSimulation", "ScheduledExecution"];

/// The causalities FMI 3.0 allows; FMI 2.0's are the same but the first.
const CAUSALITIES_3: [&str; 7] = [
    "structuralParameter",
    "parameter",
    "calculatedParameter",
    "input",
    "output",
    "local",
    "independent",
];
const VARIABILITIES: [&str; 5] = ["constant", "fixed", "tunable", "discrete", "continuous"];

/// FMI 3.0's variable elements and the types gradbed sees them as.
const FMI3_TYPES: [(&str, VarType); 14] = [
    ("Float64", VarType::Real),
    ("Float32", VarType::Other("Float32")),
    ("Int32", VarType::Integer),
    ("Int8", VarType::Other("Int8")),
    ("UInt8", VarType::Other("UInt8")),
    ("Int16", VarType::Other("Int16")),
    ("UInt16", VarType::Other("UInt16")),
    ("UInt32", VarType::Other("UInt32")),
    ("Int64", VarType::Other("Int64")),
    ("UInt64", VarType::Other("UInt64")),
    ("Boolean", VarType::Boolean),
    ("String", VarType::Other("String")),
    ("Binary", VarType::Other("Binary")),
    ("Clock", VarType::Other("Clock")),
];

/// FMI 2.0's type elements inside a `<ScalarVariable>`.
const FMI2_TYPES: [(&str, VarType); 5] = [
    ("Real", VarType::Real),
    ("Integer", VarType::Integer),
    ("Boolean", VarType::Boolean),
    ("String", VarType::Other("String")),
    ("Enumeration", VarType::Other("Enumeration")),
];

impl ModelDescription {
    /// Reads `xml` (see the [module](self)).
    pub(super) fn parse(xml: &str) -> Result<Self, String> {
        let root = parse_tree(xml)?;
        if root.name != "fmiModelDescription" {
            return Err(root.error("the root element must be <fmiModelDescription>"));
        }
        let fmi_version = root.required("fmiVersion")?;
        let version = if fmi_version.starts_with("2.") {
            2
        } else if fmi_version.starts_with("3.") {
            3
        } else {
            return Err(format!("fmiVersion \"{fmi_version}\": gradbed imports FMI 2.0 and 3.0"));
        };
        let token = root
            .required(if version == 2 { "guid" } else { "instantiationToken" })?
            .to_owned();
        let co_simulation = match root.child("CoSimulation") {
            None => None,
            Some(cs) => Some(CoSimulation {
                model_identifier: cs.required("modelIdentifier")?.to_owned(),
                once_per_process: cs.boolean("canBeInstantiatedOnlyOncePerProcess")?,
            }),
        };
        let interfaces = INTERFACES
            .into_iter()
            .filter(|name| root.child(name).is_some())
            .collect();
        let units = read_units(&root)?;
        let type_units = read_type_units(&root, version);
        let variables = match root.child("ModelVariables") {
            None => Vec::new(),
            Some(vars) => read_variables(vars, version, &type_units)?,
        };
        Ok(Self {
            version,
            interfaces,
            token,
            co_simulation,
            variables,
            units,
        })
    }
}

/// `<UnitDefinitions>`: each `<Unit>` with a `<BaseUnit>`.
fn read_units(root: &Element) -> Result<HashMap<String, UnitDef>, String> {
    let mut units = HashMap::new();
    let Some(defs) = root.child("UnitDefinitions") else {
        return Ok(units);
    };
    for unit in defs.children.iter().filter(|u| u.name == "Unit") {
        let name = unit.required("name")?;
        // A unit without a <BaseUnit> stays undefined (checked by its name).
        let Some(base) = unit.child("BaseUnit") else {
            continue;
        };
        let mut dims = DIMLESS;
        for (d, k) in dims.iter_mut().zip(BASE_UNIT_KEYS) {
            if let Some(v) = base.attr(k) {
                *d = v
                    .trim()
                    .parse()
                    .map_err(|_| base.error(format!("unit `{name}`: BaseUnit {k}=\"{v}\" is not an integer")))?;
            }
        }
        let number = |k: &str, default: f64| -> Result<f64, String> {
            match base.attr(k) {
                None => Ok(default),
                Some(v) => v
                    .trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| base.error(format!("unit `{name}`: BaseUnit {k}=\"{v}\" is not a number"))),
            }
        };
        let def = UnitDef {
            dims,
            factor: number("factor", 1.0)?,
            offset: number("offset", 0.0)?,
        };
        units.insert(name.to_owned(), def);
    }
    Ok(units)
}

/// `<TypeDefinitions>`: each real type's unit (FMI 2.0 `<SimpleType><Real unit>`,
/// FMI 3.0 `<Float64Type unit>` and `<Float32Type unit>`).
fn read_type_units(root: &Element, version: u8) -> HashMap<String, String> {
    let mut units = HashMap::new();
    let Some(defs) = root.child("TypeDefinitions") else {
        return units;
    };
    for ty in &defs.children {
        let unit = match version {
            2 if ty.name == "SimpleType" => ty.child("Real").and_then(|r| r.attr("unit")),
            3 if matches!(ty.name.as_str(), "Float64Type" | "Float32Type") => ty.attr("unit"),
            _ => None,
        };
        if let (Some(name), Some(unit)) = (ty.attr("name"), unit) {
            units.insert(name.to_owned(), unit.to_owned());
        }
    }
    units
}

fn read_variables(vars: &Element, version: u8, type_units: &HashMap<String, String>) -> Result<Vec<Variable>, String> {
    let mut out: Vec<Variable> = Vec::new();
    let mut lines: HashMap<String, usize> = HashMap::new();
    for v in &vars.children {
        // The element that carries the type, the unit and the declared type.
        let (kind, typed) = if version == 2 {
            if v.name != "ScalarVariable" {
                continue;
            }
            let Some((typed, kind)) = v
                .children
                .iter()
                .find_map(|c| FMI2_TYPES.iter().find(|(n, _)| *n == c.name).map(|(_, k)| (c, *k)))
            else {
                return Err(v.error("no type element (Real, Integer, Boolean, String or Enumeration)"));
            };
            (kind, typed)
        } else {
            let Some((_, kind)) = FMI3_TYPES.iter().find(|(n, _)| *n == v.name) else {
                continue;
            };
            (*kind, v)
        };
        let name = v.required("name")?.to_owned();
        let vr_text = v.required("valueReference")?;
        let vr: u32 = vr_text.trim().parse().map_err(|_| {
            v.error(format!(
                "valueReference=\"{vr_text}\" is not an unsigned 32-bit integer (0 to {})",
                u32::MAX
            ))
        })?;
        let causality = v.attr("causality").unwrap_or("local").to_owned();
        let allowed: &[&str] = if version == 2 {
            &CAUSALITIES_3[1..]
        } else {
            &CAUSALITIES_3
        };
        if !allowed.contains(&causality.as_str()) {
            return Err(v.error(format!(
                "causality=\"{causality}\" is not one of FMI {version}.0's: {}",
                allowed.join(", ")
            )));
        }
        let default_variability = if version == 3 && !matches!(v.name.as_str(), "Float64" | "Float32") {
            "discrete"
        } else {
            "continuous"
        };
        let variability = v.attr("variability").unwrap_or(default_variability).to_owned();
        if !VARIABILITIES.contains(&variability.as_str()) {
            return Err(v.error(format!(
                "variability=\"{variability}\" is not one of {}",
                VARIABILITIES.join(", ")
            )));
        }
        if let Some(first) = lines.insert(name.clone(), v.line) {
            return Err(v.error(format!(
                "a second variable named `{name}` (the first is at line {first}): names must be unique"
            )));
        }
        let unit = match kind {
            VarType::Real | VarType::Other("Float32") => typed
                .attr("unit")
                .map(str::to_owned)
                .or_else(|| typed.attr("declaredType").and_then(|t| type_units.get(t).cloned())),
            _ => None,
        };
        out.push(Variable {
            name,
            vr,
            causality,
            variability,
            kind,
            unit,
            is_array: version == 3 && v.child("Dimension").is_some(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_types_and_fmi3_variables_are_read() {
        let xml = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{x}">
  <CoSimulation modelIdentifier="m" canBeInstantiatedOnlyOncePerProcess="true"/>
  <UnitDefinitions>
    <Unit name="km/h"><BaseUnit m="1" s="-1" factor="0.2777777777777778"/></Unit>
    <Unit name="furlong"/>
  </UnitDefinitions>
  <TypeDefinitions><Float64Type name="Speed" unit="m/s"/></TypeDefinitions>
  <ModelVariables>
    <Float64 name="v" valueReference="1" causality="input" unit="km/h" nominal="10" start="0"/>
    <Float64 name="w" valueReference="2" causality="input" declaredType="Speed" start="0"/>
    <Int32 name="n" valueReference="3" causality="parameter" variability="fixed" start="1"/>
    <Float64 name="a" valueReference="4" causality="output"><Dimension start="3"/></Float64>
  </ModelVariables>
</fmiModelDescription>"#;
        let md = ModelDescription::parse(xml).unwrap();
        assert_eq!((md.version, md.token.as_str()), (3, "{x}"));
        assert_eq!(
            md.co_simulation,
            Some(CoSimulation {
                model_identifier: "m".into(),
                once_per_process: true
            })
        );
        assert_eq!(md.units["km/h"].dims, [0, 1, -1, 0, 0, 0, 0, 0]);
        assert_eq!(md.units["km/h"].factor, 0.2777777777777778);
        assert!(!md.units.contains_key("furlong"));
        let v = &md.variables;
        assert_eq!(
            (v[0].name.as_str(), v[0].vr, v[0].unit.as_deref()),
            ("v", 1, Some("km/h"))
        );
        assert_eq!(v[0].variability, "continuous");
        assert_eq!(v[1].unit.as_deref(), Some("m/s"));
        assert_eq!((v[2].kind, v[2].causality.as_str()), (VarType::Integer, "parameter"));
        assert!(v[3].is_array && !v[0].is_array);
        assert_eq!(v[3].causality, "output");
    }

    #[test]
    fn fmi2_units_come_from_the_variable_or_its_type() {
        let xml = r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g">
  <TypeDefinitions><SimpleType name="A"><Real unit="m/s2"/></SimpleType></TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="a" valueReference="1" causality="input"><Real declaredType="A" start="0"/></ScalarVariable>
    <ScalarVariable name="g&amp;h" valueReference="2"><Real unit="deg" start="0"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="3" causality="parameter" variability="fixed"><Integer start="0"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;
        let md = ModelDescription::parse(xml).unwrap();
        assert_eq!((md.version, md.co_simulation.is_none()), (2, true));
        let v = &md.variables;
        assert_eq!(v[0].unit.as_deref(), Some("m/s2"));
        assert_eq!((v[1].name.as_str(), v[1].unit.as_deref()), ("g&h", Some("deg")));
        assert_eq!(
            (v[1].causality.as_str(), v[1].variability.as_str()),
            ("local", "continuous")
        );
        assert_eq!((v[2].kind, v[2].unit.as_deref()), (VarType::Integer, None));
    }

    #[test]
    fn what_gradbed_reads_must_be_as_the_standard_writes_it_and_errors_name_the_line() {
        let doc = |vars: &str| {
            format!(
                "<fmiModelDescription fmiVersion=\"3.0\" instantiationToken=\"t\">\n<ModelVariables>\n{vars}\n</ModelVariables>\n</fmiModelDescription>"
            )
        };
        let cases = [
            (
                doc(r#"<Float64 name="v" valueReference="-1"/>"#),
                "modelDescription.xml line 3: <Float64 name=\"v\">: valueReference=\"-1\" is not an unsigned 32-bit integer",
            ),
            (
                doc(r#"<Float64 name="v" valueReference="1" causality="inptu"/>"#),
                "line 3: <Float64 name=\"v\">: causality=\"inptu\" is not one of FMI 3.0's",
            ),
            (
                doc("<Float64 name=\"v\" valueReference=\"1\"/>\n<Int32 name=\"v\" valueReference=\"2\"/>"),
                "line 4: <Int32 name=\"v\">: a second variable named `v` (the first is at line 3)",
            ),
            (
                doc(r#"<Float64 valueReference="1"/>"#),
                "line 3: <Float64>: no `name` attribute",
            ),
            (
                "<fmiModelDescription fmiVersion=\"2.0\"/>".to_owned(),
                "line 1: <fmiModelDescription>: no `guid` attribute",
            ),
            (
                "<fmiModelDescription fmiVersion=\"1.0\" guid=\"g\"/>".to_owned(),
                "fmiVersion \"1.0\": gradbed imports FMI 2.0 and 3.0",
            ),
            (
                "<fmiModelDescription fmiVersion=\"3.0\" instantiationToken=\"t\"><ModelVariables></fmiModelDescription>"
                    .to_owned(),
                "not well-formed XML",
            ),
            (
                "<fmiModelDescription fmiVersion=\"3.0\" instantiationToken=\"t\"><CoSimulation modelIdentifier=\"m\" canBeInstantiatedOnlyOncePerProcess=\"yes\"/></fmiModelDescription>"
                    .to_owned(),
                "<CoSimulation>: canBeInstantiatedOnlyOncePerProcess=\"yes\" is not an xs:boolean",
            ),
        ];
        for (xml, expected) in cases {
            let err = ModelDescription::parse(&xml).unwrap_err();
            assert!(err.contains(expected), "expected `{expected}` in `{err}`");
        }
    }

    #[test]
    fn entities_and_character_references_are_resolved() {
        assert_eq!(unescape("a&lt;b&#x41;&#66;&amp;").unwrap(), "a<bAB&");
        assert!(unescape("&bogus;").is_err());
    }
}
