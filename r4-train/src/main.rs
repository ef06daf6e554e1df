//! The `r4` command line.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let data = r4_train::data::Dataset::load(&args[1]).unwrap();
    let test = r4_train::data::Dataset::load(&args[2]).unwrap();
    let mut cfg = r4_train::train::TrainConfig::default();
    cfg.threads = args.get(3).map_or(0, |t| t.parse().unwrap());
    cfg.eval_every = 100;
    let t = r4_train::train::train(&cfg, &data, Some(&test), &|m, s, msg| {
        if !msg.is_empty() {
            eprintln!("member {m} step {s}: {msg}");
        }
    })
    .unwrap();
    eprintln!(
        "{:.2} ms/step, threads {}",
        t.seconds_per_step * 1e3,
        t.threads
    );
}
