fn main() {
    let path = std::env::args().nth(1).unwrap();
    let problem = dsmpc::load_scenario(std::path::Path::new(&path), &dsmpc::Catalog::built_in()).unwrap();
    let run = dsmpc::run_controller(&problem, dsmpc::Method::Dsmpc, &dsmpc::RunSettings::default());
    for f in run.fallbacks.iter().take(12) {
        println!("{} {} {}", f.step, f.agent, f);
    }
}
