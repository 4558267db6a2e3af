//! Print a summary of every model in a directory: `cargo run -p fts_models --example model_summary [dir]`.
fn main() -> Result<(), fts_models::ModelError> {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "config/models".into());
    let lib = fts_models::ModelLibrary::load_dir(dir)?;
    for m in &lib.models {
        let mesh = m.triangulate(1e-3);
        println!(
            "{:<14} faces {:>3}  edges {:>3}  vertices {:>3}  area {:>7.3} m2  triangles {:>5}  radius {:.3} m",
            m.id,
            m.faces.len(),
            m.relations.edges.len(),
            m.relations.vertices.len(),
            m.surface_area_m2(),
            mesh.triangles.len(),
            m.bounding_radius_m()
        );
    }
    Ok(())
}
