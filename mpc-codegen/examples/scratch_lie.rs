use mpc_codegen::expr::Graph;
fn main() {
    let r: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(8);
    let xs: Vec<String> = (1..=r).map(|i| format!("x{i}")).collect();
    let mut g = Graph::new();
    let f: Vec<_> = (0..r)
        .map(|i| {
            let prev = if i == 0 {
                "0.0".to_string()
            } else {
                xs[i - 1].clone()
            };
            let next = if i + 1 < r {
                format!("{} + ", xs[i + 1])
            } else {
                String::new()
            };
            let s = format!("{next}0.1 * ({}.sin() * {prev}.exp()).tanh()", xs[i]);
            g.parse_str(&s, &xs).unwrap()
        })
        .collect();
    let mut phi = g.var("x1");
    let mut lie = vec![phi];
    for k in 1..=r {
        let t = std::time::Instant::now();
        phi = g.lie_derivative(phi, &f, &xs);
        lie.push(phi);
        println!(
            "k={k} dag_ops(this)={} dag_ops(all)={} tree={} graph={} {:.2}s",
            g.count_dag_ops(&[phi]),
            g.count_dag_ops(&lie),
            g.count_ops(phi),
            g.len(),
            t.elapsed().as_secs_f64()
        );
    }
}
