// karman from C++17 through the RAII wrapper: ramp the inflow, step, save a state, replay.
//   g++ -std=c++17 -I../../include -I. main.cpp ../../target/release/libkarman.a
//       -lpthread -ldl -lm -o karman_cpp_example      (one line)
//   ./karman_cpp_example ../../fmu/resources/small.toml
#include "karman.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>

int main(int argc, char **argv) {
    try {
        auto sim = argc > 1 ? karman::Simulation::from_file(argv[1]) : karman::Simulation();
        std::printf("karman %s, %zu fluid particles\n", karman::version().c_str(),
                    sim.particle_count());
        const double dt = 0.01;
        for (int i = 0; i < 10; ++i) {
            sim.set_inflow(std::fmin(1.0, sim.time() / 0.1), 0.0);
            sim.step(dt);
        }
        // Save, step, restore from bytes, step again: the replay is bitwise the same.
        auto bytes = sim.save_state().to_bytes();
        sim.step(dt);
        const auto first = sim.coefficients();
        sim.restore_state(karman::State::from_bytes(bytes));
        sim.step(dt);
        const auto again = sim.coefficients();
        std::printf("t = %.3f  Cd = %+.5f  Cl = %+.5f  (state: %zu bytes)\n", sim.time(),
                    again.cd, again.cl, bytes.size());
        if (first.cd != again.cd || first.cl != again.cl) {
            std::fprintf(stderr, "the replay differs\n");
            return EXIT_FAILURE;
        }
        try {
            sim.set_inflow(-1.0, 0.0);
            std::fprintf(stderr, "a reversed inflow was not rejected\n");
            return EXIT_FAILURE;
        } catch (const karman::Error &e) {
            std::printf("rejected as expected (status %d): %s\n", static_cast<int>(e.status()),
                        e.what());
        }
        std::printf("C++ example finished\n");
        return EXIT_SUCCESS;
    } catch (const karman::Error &e) {
        std::fprintf(stderr, "%s\n", e.what());
        return EXIT_FAILURE;
    }
}
