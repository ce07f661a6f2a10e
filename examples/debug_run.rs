fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut p = dsmpc::load_scenario(std::path::Path::new(&args[1]), &dsmpc::catalog()).unwrap();
    p.tuning.tp = args[2].parse().unwrap();
    p.steps = args[3].parse().unwrap();
    let run = dsmpc::run_dsmpc(&p, &dsmpc::RunSettings::default());
    for t in 0..run.steps() {
        println!(
            "t={t} eta={:?} solves={:?} st={:?}",
            run.etas[t], run.solves[t], run.statuses[t]
        );
        println!(
            "   x={:?}",
            run.states[t]
                .iter()
                .map(|x| x.iter().map(|v| (v * 1000.0).round() / 1000.0).collect::<Vec<_>>())
                .collect::<Vec<_>>()
        );
    }
    println!("{:?}", run.outcome);
}
