//! VTK XML frames (`.vtu`, written with vtkio) and the `.pvd` series that lists them, readable
//! by ParaView and meshio. The `.pvd` is rewritten (to a temporary file, then renamed) after each
//! frame, so it always lists exactly the frames on disk.

use crate::particles::Particles;
use crate::solver::hydrostatic::HydrostaticPressure;
use std::io;
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, UnstructuredGridPiece, Version,
    VertexNumbers, Vtk,
};

/// Write one frame of the particles (fluid, walls and strips; the field `kind` tells them apart:
/// 0 fluid, 1 wall, 2 inlet, 3 outlet). `level` is the resolution level (0 finest), `pair` the
/// id of a particle's split/merge pair (0 = free), `diameter` its current diameter. `pressure`
/// is the whole pressure: the particles' own plus the `hydrostatic` part that balances a
/// streamwise body acceleration ([`crate::Simulation::hydrostatic_pressure`]).
pub fn write_frame(
    path: &Path,
    ps: &Particles,
    hydrostatic: HydrostaticPressure,
    time: f64,
) -> io::Result<()> {
    let n = ps.len();
    let points: Vec<f64> = (0..n).flat_map(|i| [ps.x[i], ps.y[i], 0.0]).collect();
    let velocity: Vec<f64> = (0..n).flat_map(|i| [ps.vx[i], ps.vy[i], 0.0]).collect();
    let kind: Vec<i32> = ps.kind.iter().map(|&k| k as i32).collect();
    let level: Vec<i32> = ps.level.iter().map(|&l| l as i32).collect();
    let pair: Vec<i32> = ps.pair.iter().map(|&p| p as i32).collect();
    let pressure: Vec<f64> = (0..n).map(|i| ps.p[i] + hydrostatic.at(ps.x[i])).collect();
    let scalar = |name: &str, v: &[f64]| Attribute::scalars(name, 1).with_data(v.to_vec());
    let cells = Cells {
        cell_verts: VertexNumbers::XML {
            connectivity: (0..n as u64).collect(),
            offsets: (1..=n as u64).collect(),
        },
        types: vec![CellType::Vertex; n],
    };
    let vtk = Vtk {
        version: Version::new((1, 0)),
        title: format!("karman particles t = {time}"),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::inline(UnstructuredGridPiece {
            points: points.into(),
            cells,
            data: Attributes {
                point: vec![
                    Attribute::vectors("velocity").with_data(velocity),
                    scalar("pressure", &pressure),
                    scalar("density", &ps.rho),
                    scalar("vorticity", &ps.vorticity),
                    scalar("mass", &ps.mass),
                    scalar("diameter", &ps.diameter),
                    Attribute::scalars("kind", 1).with_data(kind),
                    Attribute::scalars("level", 1).with_data(level),
                    Attribute::scalars("pair", 1).with_data(pair),
                ],
                cell: vec![],
            },
        }),
    };
    let file = std::fs::File::create(path)?;
    vtk.write_xml(io::BufWriter::new(file))
        .map_err(|e| io::Error::other(format!("writing {}: {e}", path.display())))
}

/// A series of frames `dir/particles_NNNNN.vtu` listed in `dir/particles.pvd`.
pub struct VtkSeries {
    dir: PathBuf,
    frames: Vec<(f64, String)>,
}

impl VtkSeries {
    pub fn new(dir: &Path) -> io::Result<VtkSeries> {
        std::fs::create_dir_all(dir)?;
        let s = VtkSeries {
            dir: dir.to_path_buf(),
            frames: Vec::new(),
        };
        s.write_pvd()?;
        Ok(s)
    }

    pub fn frame_count(&self) -> usize {
        self.frames.len()
    }

    pub fn write(
        &mut self,
        ps: &Particles,
        hydrostatic: HydrostaticPressure,
        time: f64,
    ) -> io::Result<()> {
        let name = format!("particles_{:05}.vtu", self.frames.len());
        write_frame(&self.dir.join(&name), ps, hydrostatic, time)?;
        self.frames.push((time, name));
        self.write_pvd()
    }

    fn write_pvd(&self) -> io::Result<()> {
        super::write_atomically(&self.dir.join("particles.pvd"), |f| {
            writeln!(f, "<?xml version=\"1.0\"?>")?;
            writeln!(
                f,
                "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">"
            )?;
            writeln!(f, "  <Collection>")?;
            for (t, name) in &self.frames {
                writeln!(
                    f,
                    "    <DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{name}\"/>"
                )?;
            }
            writeln!(f, "  </Collection>")?;
            writeln!(f, "</VTKFile>")
        })
    }
}
