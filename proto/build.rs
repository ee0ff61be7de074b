//! Compiles the .proto files with protox (pure Rust: no system protoc) and generates tonic code,
//! plus the encoded file descriptor set for gRPC server reflection.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let files = ["proto/tt/league/v1/league.proto"];
    for f in &files {
        println!("cargo:rerun-if-changed={f}");
    }
    let fds = protox::compile(files, ["proto"])?;
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(
        out.join("league_descriptor.bin"),
        prost::Message::encode_to_vec(&fds),
    )?;
    // Every message serialises to JSON (the coordinator's dashboard API); oneofs and enums
    // with snake_case names.
    tonic_prost_build::configure()
        .type_attribute(
            ".tt.league.v1",
            "#[derive(serde::Serialize)] #[serde(rename_all = \"snake_case\")]",
        )
        .compile_fds(fds)?;
    Ok(())
}
