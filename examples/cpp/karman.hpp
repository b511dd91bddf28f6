// karman.hpp: a C++17 RAII wrapper over the karman C ABI (include/karman.h).
// Failures throw karman::Error (status + the library's message); handles free themselves.
#pragma once

#include "karman.h"

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace karman {

/// A failed call: the status and the library's reason.
class Error : public std::runtime_error {
public:
    Error(KarmanStatus status, const std::string &what)
        : std::runtime_error(what + ": " + karman_last_error_message()), status_(status) {}
    KarmanStatus status() const noexcept { return status_; }

private:
    KarmanStatus status_;
};

inline void check(KarmanStatus status, const char *what) {
    if (status != KARMAN_OK) throw Error(status, what);
}

struct Force { double fx, fy; };
struct Coefficients { double cd, cl; };

/// A saved state: copyable to bytes and back.
class State {
public:
    explicit State(KarmanState *raw) : raw_(raw) {}
    static State from_bytes(const std::vector<std::uint8_t> &bytes) {
        KarmanState *raw = nullptr;
        check(karman_state_deserialize(bytes.data(), bytes.size(), &raw), "karman_state_deserialize");
        return State(raw);
    }
    std::vector<std::uint8_t> to_bytes() const {
        std::size_t size = 0;
        check(karman_state_serialize(raw_.get(), nullptr, 0, &size), "karman_state_serialize");
        std::vector<std::uint8_t> bytes(size);
        check(karman_state_serialize(raw_.get(), bytes.data(), bytes.size(), &size),
              "karman_state_serialize");
        bytes.resize(size);
        return bytes;
    }
    const KarmanState *get() const noexcept { return raw_.get(); }

private:
    struct Free { void operator()(KarmanState *s) const noexcept { karman_state_free(s); } };
    std::unique_ptr<KarmanState, Free> raw_;
};

/// A simulation: movable, not copyable (save a State to copy one).
class Simulation {
public:
    /// A built-in scene by name or a scene file by path; empty: the default scene.
    explicit Simulation(const std::string &scene = "") {
        KarmanSimulation *raw = nullptr;
        check(karman_create(scene.empty() ? nullptr : scene.c_str(), &raw), "karman_create");
        raw_.reset(raw);
    }
    /// A scene and "key.path=value" overrides.
    Simulation(const std::string &scene, const std::vector<std::string> &overrides) {
        std::vector<const char *> ptrs;
        for (const auto &o : overrides) ptrs.push_back(o.c_str());
        KarmanSimulation *raw = nullptr;
        check(karman_create_with_overrides(scene.c_str(), ptrs.data(), ptrs.size(), &raw),
              "karman_create_with_overrides");
        raw_.reset(raw);
    }
    static Simulation from_toml(const std::string &toml) {
        KarmanSimulation *raw = nullptr;
        check(karman_create_from_toml(toml.c_str(), &raw), "karman_create_from_toml");
        return Simulation(raw);
    }
    static Simulation from_file(const std::string &path) {
        KarmanSimulation *raw = nullptr;
        check(karman_create_from_file(path.c_str(), &raw), "karman_create_from_file");
        return Simulation(raw);
    }

    void set_inflow(double u, double v) { check(karman_set_inflow(get(), u, v), "karman_set_inflow"); }
    void set_frame_acceleration(double ax, double ay) {
        check(karman_set_frame_acceleration(get(), ax, ay), "karman_set_frame_acceleration");
    }
    /// Advance by dt (s); throws Error with status KARMAN_UNSTABLE (state unchanged) if unstable.
    void step(double dt) { check(karman_step(get(), dt), "karman_step"); }

    double time() const { double t = 0; check(karman_get_time(get(), &t), "karman_get_time"); return t; }
    Force force() const {
        Force f{};
        check(karman_get_force(get(), &f.fx, &f.fy), "karman_get_force");
        return f;
    }
    Coefficients coefficients() const {
        Coefficients c{};
        check(karman_get_coefficients(get(), &c.cd, &c.cl), "karman_get_coefficients");
        return c;
    }
    std::size_t particle_count() const {
        std::size_t n = 0;
        check(karman_get_particle_count(get(), &n), "karman_get_particle_count");
        return n;
    }
    std::size_t probe_count() const {
        std::size_t n = 0;
        check(karman_get_probe_count(get(), &n), "karman_get_probe_count");
        return n;
    }
    KarmanProbeValues probe(std::size_t index) const {
        KarmanProbeValues p{};
        check(karman_get_probe(get(), index, &p), "karman_get_probe");
        return p;
    }
    void write_vtk(const std::string &path) const {
        check(karman_write_vtk(get(), path.c_str()), "karman_write_vtk");
    }
    State save_state() const {
        KarmanState *raw = nullptr;
        check(karman_save_state(get(), &raw), "karman_save_state");
        return State(raw);
    }
    void restore_state(const State &state) {
        check(karman_restore_state(get(), state.get()), "karman_restore_state");
    }

    KarmanSimulation *get() const noexcept { return raw_.get(); }

private:
    explicit Simulation(KarmanSimulation *raw) : raw_(raw) {}
    struct Free { void operator()(KarmanSimulation *s) const noexcept { karman_free(s); } };
    std::unique_ptr<KarmanSimulation, Free> raw_;
};

inline std::string version() { return karman_version(); }

}  // namespace karman
