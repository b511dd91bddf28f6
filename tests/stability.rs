//! The stability suite's cases at their quick size (`karman study stability --quick`): each
//! test fails when its case's stated expectation does not hold. The documented figures come
//! from the full size (`karman study stability`, docs/stability.md).

use karman::study::stability::{cases, Size, Suite};

fn check(name: &str) {
    let case = cases()
        .into_iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no case {name}"));
    let outcome = (case.run)(&Suite::at(Size::Quick)).unwrap_or_else(|e| panic!("{name}: {e}"));
    println!("{name}: {} {:?}", outcome.note, outcome.figures);
    assert!(
        outcome.passed,
        "{name}: expected {}; got {} {:?}",
        case.expectation, outcome.note, outcome.figures
    );
    for (figure, value) in &outcome.figures {
        assert!(value.is_finite(), "{name}: {figure} = {value}");
    }
}

macro_rules! case_tests {
    ($($test:ident => $name:literal),* $(,)?) => {
        $( #[test] fn $test() { check($name); } )*

        #[test]
        fn every_case_has_a_test() {
            let tested = [$($name),*];
            for case in cases() {
                assert!(tested.contains(&case.name), "case {} has no test", case.name);
            }
        }
    };
}

case_tests! {
    stiff_re1 => "re1",
    stiff_re10 => "re10",
    extreme_re1e5 => "re1e5",
    impulsive_start => "impulsive-start",
    inflow_jump => "inflow-jump",
    inflow_reversal_is_refused => "inflow-reversal",
    dipole_through_outlet => "dipole-through-outlet",
    large_frame_acceleration => "frame-acceleration",
    long_communication_step => "long-communication-step",
    tiny_communication_step => "tiny-communication-step",
    force_does_not_depend_on_the_step_size => "step-size-independence",
    zero_and_negative_steps_are_refused => "zero-and-negative-step",
    non_finite_inputs_are_refused => "non-finite-inputs",
    unstable_step_rolls_back => "unstable-step-rollback",
    coarse_resolution => "coarse-5-per-diameter",
    fine_resolution => "finest-in-10-minutes",
    threads_give_bitwise_equal_forces => "threads-1-vs-2",
}
