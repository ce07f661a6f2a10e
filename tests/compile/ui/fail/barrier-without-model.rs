//! A barrier must say which model it is for.
#[dsmpc::barrier]
pub mod lonely {
    pub fn h(x: &State) -> f64 {
        x.px
    }
}

fn main() {}
