//! URDF text made up for tests and benchmarks: large files a hostile user might hand over.

/// A chain of `n` revolute joints `j1…jn` from link `l0` to `ln`, each link a 1 kg body.
pub fn chain(n: usize) -> String {
    let mut s = String::from("<robot name=\"long\">\n<link name=\"l0\"/>\n");
    for i in 1..=n {
        s.push_str(&format!(
            "<joint name=\"j{i}\" type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{i}\"/>\
             <origin xyz=\"0 0 0.01\"/><axis xyz=\"0 0 1\"/>\
             <limit lower=\"-1\" upper=\"1\" effort=\"10\" velocity=\"1\"/></joint>\n\
             <link name=\"l{i}\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" ixy=\"0\" \
             ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link>\n",
            i - 1
        ));
    }
    s.push_str("</robot>\n");
    s
}

/// `text`, a URDF, with `n` extra links hung from link `parent` by fixed joints (links that
/// are not part of the arm, merged into the body that carries them).
pub fn with_extra_links(text: &str, parent: &str, n: usize) -> String {
    let mut extra = String::new();
    for i in 0..n {
        extra.push_str(&format!(
            "<link name=\"extra{i}\"/><joint name=\"extra_joint{i}\" type=\"fixed\">\
             <parent link=\"{parent}\"/><child link=\"extra{i}\"/></joint>\n"
        ));
    }
    match text.rfind("</robot>") {
        Some(end) => format!("{}{extra}{}", &text[..end], &text[end..]),
        None => text.to_string(),
    }
}

/// A `<robot>` holding `depth` nested elements.
pub fn nested(depth: usize) -> String {
    format!(
        "<robot name=\"deep\">{}{}</robot>",
        "<a>".repeat(depth),
        "</a>".repeat(depth)
    )
}
