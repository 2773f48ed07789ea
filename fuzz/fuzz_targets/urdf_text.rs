#![no_main]
//! Any bytes as a URDF; an arm that is read is generated as Rust and parsed back, and must
//! hold exactly the use and the eight consts (no input became code).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Some(src) = armloop_fuzz::urdf_text(data) {
        let file = syn::parse_file(&src).expect("generated source parses");
        let items: Vec<String> = file
            .items
            .iter()
            .map(|i| match i {
                syn::Item::Use(_) => "use".to_string(),
                syn::Item::Const(c) => c.ident.to_string(),
                _ => "other".to_string(),
            })
            .collect();
        assert_eq!(
            items,
            [
                "use",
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
    }
});
