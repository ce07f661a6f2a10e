//! Generated functions never touch the heap: a counting allocator proves it.

use dsmpc::models::BUILT_IN;
mod counting;

use counting::in_this_thread;

#[test]
fn generated_functions_do_not_allocate() {
    // Buffers large enough for every model, allocated before counting starts.
    let x = [0.3; 16];
    let u = [0.1; 16];
    let p = [0.1; 16];
    let phi = [0.5; 16];
    let mut out = [0.0; 16];
    let mut a = [0.0; 256];
    let mut b = [0.0; 256];
    let mut gu = [0.0; 16];
    let plan: Vec<_> = BUILT_IN.iter().map(|v| (v.model, v.barriers, v.lyapunov)).collect();
    let before = in_this_thread();
    for (m, bs, l) in &plan {
        let (nx, nu, np) = (m.nx(), m.nu(), m.param_names().len());
        m.step(&x[..nx], &u[..nu], &p[..np], &mut out[..nx]);
        m.linearize(
            &x[..nx],
            &u[..nu],
            &p[..np],
            &mut out[..nx],
            &mut a[..nx * nx],
            &mut b[..nx * nu],
        );
        m.backup(&x[..nx], &p[..np], &u[..nu], &u[..nu], &mut gu[..nu], &mut b[..nu * nx]);
        for bar in bs.iter() {
            let (deg, nb) = (bar.relative_degree(), bar.param_names().len());
            bar.psi(&x[..nx], &u[..nu], &p[..np], &p[..nb], &phi[..deg], &mut out[..=deg]);
            bar.psi_m_gradient(
                &x[..nx],
                &u[..nu],
                &p[..np],
                &p[..nb],
                &phi[..deg],
                &mut a[..nx],
                &mut gu[..nu],
            );
            bar.h_gradient(&x[..nx], &p[..nb], &mut a[..nx]);
        }
        l.derivatives(&x[..nx], &[], &mut out[..nx], &mut a[..nx * nx]);
    }
    assert_eq!(in_this_thread(), before);
}
