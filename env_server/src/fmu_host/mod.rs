//! Hosting FMI 3.0 Co-Simulation FMUs as environments (docs/fmi.md, serving an FMU): the
//! FMUs the operator allowed (`--fmu NAME=PATH`) are unpacked, described and loaded once at
//! start (`Catalog`), and each world is one instance of one of them (`FmuWorld`) stepped by
//! its default experiment's step. The dm_env_rpc side is `server::dm_env_rpc::fmu_world`.

pub mod archive;
pub mod description;
pub mod error;
pub mod library;

use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use description::{Description, HostCausality, HostType, HostVar};
pub use error::FmuHostError;
pub use library::{HostValues, Instance, Library};

/// One FMU the server may serve.
#[derive(Debug)]
pub struct LoadedFmu {
    pub name: String,
    pub path: PathBuf,
    pub description: Description,
    pub library: Arc<Library>,
}

impl LoadedFmu {
    /// Unpacks `path`, reads its description and loads its x86_64-linux library.
    pub fn load(name: &str, path: &Path) -> Result<LoadedFmu, FmuHostError> {
        let ctx = |e: FmuHostError| match e {
            FmuHostError::Malformed(m) => {
                FmuHostError::Malformed(format!("FMU {name} ({}): {m}", path.display()))
            }
            other => other,
        };
        let dir =
            std::env::temp_dir().join(format!("env_server-fmu-{}-{}", std::process::id(), name));
        let _ = std::fs::remove_dir_all(&dir);
        let loaded = (|| {
            let xml = archive::unpack(path, &dir)?;
            let description = description::parse(&xml)?;
            let lib = dir
                .join("binaries")
                .join("x86_64-linux")
                .join(format!("{}.so", description.identifier));
            if !lib.is_file() {
                return Err(FmuHostError::Malformed(format!(
                    "no binaries/x86_64-linux/{}.so in the archive",
                    description.identifier
                )));
            }
            let library = Arc::new(Library::load(&lib)?);
            Ok(LoadedFmu {
                name: name.into(),
                path: path.into(),
                description,
                library,
            })
        })()
        .map_err(ctx);
        // the library stays mapped once loaded; its unpacked files are not needed
        let _ = std::fs::remove_dir_all(&dir);
        loaded
    }
}

/// The FMUs a server was allowed to load, by name.
#[derive(Debug, Default)]
pub struct Catalog {
    fmus: Vec<Arc<LoadedFmu>>,
}

impl Catalog {
    /// Loads each `(name, path)`; the first that fails is the error (the server does not start).
    pub fn load(list: &[(String, PathBuf)]) -> Result<Catalog, FmuHostError> {
        let mut fmus: Vec<Arc<LoadedFmu>> = Vec::new();
        for (name, path) in list {
            if fmus.iter().any(|f| &f.name == name) {
                return Err(FmuHostError::Invalid(format!(
                    "FMU name {name:?} given twice"
                )));
            }
            let f = LoadedFmu::load(name, path)?;
            tracing::info!(fmu = %name, path = %path.display(), model = %f.description.model_name,
                variables = f.description.vars.len(), "FMU loaded");
            fmus.push(Arc::new(f));
        }
        Ok(Catalog { fmus })
    }

    pub fn get(&self, name: &str) -> Result<Arc<LoadedFmu>, FmuHostError> {
        self.fmus.iter().find(|f| f.name == name).cloned().ok_or_else(|| {
            let known: Vec<&str> = self.fmus.iter().map(|f| f.name.as_str()).collect();
            FmuHostError::Invalid(format!(
                "no FMU named {name:?} was allowed on this server (allowed: {known:?}; start it with --fmu NAME=PATH)"
            ))
        })
    }

    pub fn is_empty(&self) -> bool {
        self.fmus.is_empty()
    }
}

/// Parses `NAME=PATH`.
pub fn parse_flag(s: &str) -> Result<(String, PathBuf), String> {
    let (name, path) = s
        .split_once('=')
        .ok_or_else(|| format!("--fmu {s:?}: NAME=PATH wanted"))?;
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        return Err(format!("--fmu {s:?}: NAME of letters, digits, '_' and '-'"));
    }
    Ok((name.to_string(), PathBuf::from(path)))
}

/// Zeroed values of `v`'s type and size.
pub fn zeros(v: &HostVar) -> HostValues {
    let n = v.len();
    match v.ty {
        HostType::Float32 => HostValues::F32(vec![0.0; n]),
        HostType::Float64 => HostValues::F64(vec![0.0; n]),
        HostType::Int32 => HostValues::I32(vec![0; n]),
        HostType::UInt64 => HostValues::U64(vec![0; n]),
        HostType::Boolean => HostValues::Bool(vec![false; n]),
    }
}

/// One world: an instance of an FMU, its parameters, its time.
#[derive(Debug)]
pub struct FmuWorld {
    pub fmu: Arc<LoadedFmu>,
    inst: Instance,
    params: Vec<(u32, HostValues)>,
    time: f64,
    over: bool,
}

impl FmuWorld {
    /// A new instance of `fmu`, initialised with `params` (value reference, values).
    pub fn new(
        fmu: Arc<LoadedFmu>,
        instance_name: &str,
        params: Vec<(u32, HostValues)>,
    ) -> Result<FmuWorld, FmuHostError> {
        let inst = Instance::new(fmu.library.clone(), instance_name, &fmu.description.token)?;
        let mut w = FmuWorld {
            fmu,
            inst,
            params,
            time: 0.0,
            over: false,
        };
        w.init()?;
        Ok(w)
    }

    fn init(&mut self) -> Result<(), FmuHostError> {
        self.inst.enter_initialization(0.0)?;
        for (vr, v) in &self.params {
            self.inst.set(&[*vr], v)?;
        }
        self.inst.exit_initialization()?;
        self.time = 0.0;
        self.over = false;
        Ok(())
    }

    /// Back to time 0 with the same parameters (`fmi3Reset`, then initialisation).
    pub fn restart(&mut self) -> Result<(), FmuHostError> {
        self.inst.reset()?;
        self.init()
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    /// Has the FMU ended (it asked to terminate, or its default experiment's stop time came)?
    pub fn over(&self) -> bool {
        self.over
    }

    pub fn set(&mut self, vr: u32, v: &HostValues) -> Result<(), FmuHostError> {
        self.inst.set(&[vr], v)
    }

    pub fn get(&mut self, var: &HostVar) -> Result<HostValues, FmuHostError> {
        let mut out = zeros(var);
        self.inst.get(&[var.vr], &mut out)?;
        Ok(out)
    }

    /// One `fmi3DoStep` of the default experiment's step; true when the FMU has ended.
    pub fn step(&mut self) -> Result<bool, FmuHostError> {
        if self.over {
            return Err(FmuHostError::Invalid(
                "the FMU has ended: reset the world to play again".into(),
            ));
        }
        let h = self.fmu.description.step_size;
        let s = self.inst.do_step(self.time, h)?;
        self.time = s.last_time;
        let stop = self.fmu.description.stop_time;
        self.over = s.terminate || stop.is_some_and(|t| self.time >= t - 1e-9 * t.abs().max(1.0));
        if self.over {
            let _ = self.inst.terminate();
        }
        Ok(self.over)
    }
}
