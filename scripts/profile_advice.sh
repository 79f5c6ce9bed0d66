#!/usr/bin/env bash
# First build (dependencies included) and rebuild after editing the declaration, of a user crate
# with one linear_mpc (double integrator: first build at N = 20, rebuild at N = 50), with cargo's default dev profile and
# with [profile.dev.build-override] opt-level = 3. Prints CPU (user+sys) and wall.
set -u
root=${1:-$(cd "$(dirname "$0")/.." && pwd)}; out=${2:-/dev/stdout}
for opt in 0 3; do
  d=$(mktemp -d /tmp/prof.XXXX); mkdir -p $d/src
  cat > $d/Cargo.toml <<TOML
[package]
name = "user_crate"
version = "0.0.0"
edition = "2024"
publish = false
[dependencies]
mpc = { path = "$root" }
[workspace]
TOML
  [ $opt = 3 ] && printf '\n[profile.dev.build-override]\nopt-level = 3\n' >> $d/Cargo.toml
  for n in 20 50; do
  cat > $d/src/main.rs <<RS
#[mpc::linear_mpc(a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 1.0), r = [[0.1]],
    horizon = $n, u_min = [-1.0], u_max = [1.0], x_min = [-10.0, -2.0], x_max = [10.0, 2.0])]
pub struct DoubleIntegrator;
fn main() { let mut c = DoubleIntegratorMpc::new(); println!("{:?}", c.step(&[1.0, 0.0]).map(|s| s.u)); }
RS
  cd $d
  if [ $n = 20 ]; then
    /usr/bin/time -f "profile build_override_opt=$opt first_build N=$n wall=%e cpu=%U+%S" nice -n 10 cargo build -q 2>> $out
  else
    /usr/bin/time -f "profile build_override_opt=$opt rebuild N=$n wall=%e cpu=%U+%S" nice -n 10 cargo build -q 2>> $out
  fi
  done
  rm -rf $d
done
