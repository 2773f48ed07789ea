//! `UrdfArm::to_rust` writes data, never code: every string from the input is an escaped
//! string literal, and the generated file holds exactly the expected items.
use armloop_urdf::{parse, Selection};

/// Names that end a line comment (`\n`, `\r`), look like line ends to other tools
/// (U+2028/U+2029), end a block comment (`*/`) or a literal (`"`, `\`), or open and close a
/// block (`{`, `}`); each with an attempt at code after it.
const HOSTILE: [&str; 8] = [
    "a\nfn injected() {}",
    "b\r\ninclude_str!(\"/etc/passwd\");",
    "c\u{2028}pub fn x() {}\u{2029}",
    "d */ fn y() {} /*",
    "e\"; fn z() {} const W: &str = \"",
    "f\\",
    "g{",
    "h}}; fn q() {",
];

/// The text as XML attribute content: every character escaped as a character reference.
fn attr(s: &str) -> String {
    s.chars().map(|c| format!("&#{};", c as u32)).collect()
}

fn urdf(robot: &str, names: &[&str; 8]) -> String {
    // base link names[0] -> joint names[1] (revolute) -> link names[2] -> joint names[3]
    // (continuous) -> link names[4] (tip) ... the rest name a fixed joint and a link below.
    let inertial = r#"<inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;
    format!(
        r#"<robot name="{robot}">
  <link name="{l0}"/>
  <joint name="{j1}" type="revolute"><parent link="{l0}"/><child link="{l2}"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="2"/></joint>
  <link name="{l2}">{inertial}</link>
  <joint name="{j3}" type="continuous"><parent link="{l2}"/><child link="{l4}"/><origin xyz="0.5 0 0"/><axis xyz="0 1 0"/></joint>
  <link name="{l4}">{inertial}</link>
  <joint name="{j5}" type="fixed"><parent link="{l4}"/><child link="{l6}"/><origin xyz="0.2 0 0"/></joint>
  <link name="{l6}"/>
  <link name="{l7}"/>
</robot>"#,
        robot = attr(robot),
        l0 = attr(names[0]),
        j1 = attr(names[1]),
        l2 = attr(names[2]),
        j3 = attr(names[3]),
        l4 = attr(names[4]),
        j5 = attr(names[5]),
        l6 = attr(names[6]),
        l7 = attr(names[7]),
    )
}

fn str_value(e: &syn::Expr) -> String {
    match e {
        syn::Expr::Lit(syn::ExprLit {
            lit: syn::Lit::Str(s),
            ..
        }) => s.value(),
        other => panic!("not a string literal: {}", quote_of(other)),
    }
}

fn quote_of(e: &syn::Expr) -> String {
    format!("{:?}", std::mem::discriminant(e))
}

fn doc_of(attrs: &[syn::Attribute]) -> Vec<String> {
    attrs
        .iter()
        .filter(|a| a.path().is_ident("doc"))
        .map(|a| match &a.meta {
            syn::Meta::NameValue(nv) => str_value(&nv.value),
            _ => panic!("doc attribute of another form"),
        })
        .collect()
}

#[test]
fn hostile_names_become_escaped_literals_and_the_file_holds_exactly_the_expected_items() {
    for (i, robot) in HOSTILE.iter().enumerate() {
        // Each hostile string as the robot, and (rotated) as every link and joint name.
        let mut names = HOSTILE;
        names.rotate_left(i);
        let text = urdf(robot, &names);
        let file = format!("dir{}/arm.urdf", HOSTILE[(i + 3) % 8]);
        let sel = Selection {
            base: names[0].into(),
            tip: names[6].into(),
            tool: None,
            locks: Vec::new(),
        };
        let arm = parse(&file, &text, &sel).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(arm.robot, *robot);
        let src = arm.to_rust([0.0, 0.0, -9.81]);
        // No raw line or paragraph break but the generator's own newlines.
        for c in ['\r', '\u{2028}', '\u{2029}'] {
            assert!(!src.contains(c), "a raw {c:?} in the output: {src}");
        }
        let parsed = syn::parse_file(&src).unwrap_or_else(|e| panic!("{e}\n{src}"));
        // Exactly: the use, then the consts, nothing injected.
        let mut consts = Vec::new();
        let mut uses = 0;
        for item in &parsed.items {
            match item {
                syn::Item::Use(_) => uses += 1,
                syn::Item::Const(c) => consts.push(c),
                other => panic!("an unexpected item: {}", item_kind(other)),
            }
        }
        assert_eq!(uses, 1);
        let idents: Vec<String> = consts.iter().map(|c| c.ident.to_string()).collect();
        assert_eq!(
            idents,
            [
                "SOURCE",
                "ROBOT",
                "BASE",
                "TIP_LINK",
                "JOINT_NAMES",
                "JOINTS",
                "TIP",
                "GRAVITY"
            ]
        );
        // The strings are the input, exactly.
        let value = |name: &str| {
            let c = consts.iter().find(|c| c.ident == name).unwrap();
            str_value(&c.expr)
        };
        assert_eq!(value("SOURCE"), file);
        assert_eq!(value("ROBOT"), *robot);
        assert_eq!(value("BASE"), names[0]);
        assert_eq!(value("TIP_LINK"), names[6]);
        let joints = consts.iter().find(|c| c.ident == "JOINT_NAMES").unwrap();
        let syn::Expr::Array(a) = &*joints.expr else {
            panic!("JOINT_NAMES is not an array");
        };
        let got: Vec<String> = a.elems.iter().map(str_value).collect();
        assert_eq!(got, [names[1], names[3]]);
        // Doc comments are fixed text: none carries an input string.
        for c in &consts {
            for d in doc_of(&c.attrs) {
                for h in HOSTILE {
                    assert!(!d.contains(h), "a doc comment holds input: {d:?}");
                }
            }
        }
        // Line comments are fixed text too (syn drops them, so look at the source).
        for line in src.lines().filter(|l| l.trim_start().starts_with("//")) {
            let l = line.trim_start();
            assert!(
                l.starts_with("///")
                    || l == "// Generated by `armloop model --rust` from a URDF (SOURCE, ROBOT, BASE and TIP_LINK"
                    || l == "// below say which). Do not edit; regenerate from the URDF.",
                "an unexpected comment: {l:?}"
            );
        }
    }
}

fn item_kind(i: &syn::Item) -> &'static str {
    match i {
        syn::Item::Fn(_) => "fn",
        syn::Item::Macro(_) => "macro call",
        syn::Item::Static(_) => "static",
        syn::Item::Struct(_) => "struct",
        syn::Item::Mod(_) => "mod",
        syn::Item::Impl(_) => "impl",
        _ => "another item",
    }
}

#[test]
fn an_error_about_a_hostile_name_is_one_line() {
    for h in HOSTILE {
        let mut names = ["l0", "j1", "l2", "j3", "l4", "j5", "l6", "l7"];
        names[1] = h;
        let text = urdf("r", &names).replacen("effort=\"10\"", "effort=\"0\"", 1);
        let sel = Selection {
            base: names[0].into(),
            tip: names[6].into(),
            tool: None,
            locks: Vec::new(),
        };
        let e = parse(&format!("x{h}.urdf"), &text, &sel)
            .unwrap_err()
            .to_string();
        assert!(!e.contains('\n') && !e.contains('\r'), "one line: {e:?}");
        assert!(!e.contains('\u{2028}') && !e.contains('\u{2029}'), "{e:?}");
        assert!(e.contains("effort must be > 0"), "{e}");
    }
}
