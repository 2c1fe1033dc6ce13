fn main() {
    let path = std::env::args().nth(1);
    let loaded = geardyn::pipeline::load(path.as_deref().map(std::path::Path::new)).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    for w in &loaded.warnings {
        eprintln!("{}", geardyn::scenario::error::format_warning(&loaded.source.file, w));
    }
    let s = geardyn::pipeline::study(loaded, &Default::default()).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    println!(
        "{} dofs, {} springs, split {:?}",
        s.model.n_dofs(),
        s.model.springs.len(),
        s.modal.split_stages
    );
    for m in &s.modal.modes {
        println!(
            "{:3} {:10.3} x{} {:?} {:?}",
            m.index,
            m.frequency_hz,
            m.multiplicity,
            m.class,
            m.stage.map(|i| s.model.stages[i].name.clone())
        );
    }
}
