//! The FMI 2.0 and 3.0 co-simulation C API, as much of it as gradbed calls, declared in
//! Rust from the standard's headers (`fmi2FunctionTypes.h`, `fmi3FunctionTypes.h`) and
//! bound at run time: the FMU's shared library is opened with `libloading` and each
//! function looked up by its standard name. Nothing is generated or compiled from C at
//! build time.
//!
//! The types, as the standard defines them on every platform gradbed runs on: an
//! instance is an opaque pointer, a value reference a `uint32_t` (`unsigned int`), a
//! status an `int`-sized enum (0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal, FMI 2.0's
//! 5 Pending), FMI 2.0's Boolean an `int` and FMI 3.0's a C `bool`, a size a `size_t`.
//!
//! [`Instance`] is the safe face: it owns an instance and what the FMU may keep pointers
//! to (its name, resource location, callbacks and environment) for as long as the
//! instance lives, frees it when dropped, and turns every status other than OK and
//! Warning into an error naming the function and the status, followed by the last
//! message the FMU logged, if any.

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::path::Path;
use std::sync::{Arc, Mutex};

use libloading::Library;

/// FMI 2.0's and 3.0's status, as returned by every function.
type Status = c_int;

const STATUS_OK: Status = 0;
const STATUS_WARNING: Status = 1;
const STATUS_FATAL: Status = 4;

/// The name of FMI `version`'s status `s` (`fmi2Error`, `fmi3Discard`, ...).
fn status_name(version: u8, s: Status) -> String {
    let name = match (s, version) {
        (0, _) => "OK",
        (1, _) => "Warning",
        (2, _) => "Discard",
        (3, _) => "Error",
        (4, _) => "Fatal",
        (5, 2) => "Pending",
        _ => return format!("status {s} (not an fmi{version}Status)"),
    };
    format!("fmi{version}{name}")
}

// ---------------------------------------------------------------------------------
// FMI 2.0 (fmi2FunctionTypes.h).

type Fmi2Component = *mut c_void;
type Fmi2Boolean = c_int;

/// `fmi2CallbackLogger`. The standard's type is variadic (`..., fmi2String message,
/// ...)`: the message is a printf format whose arguments follow. Rust cannot define a
/// variadic function, so the logger takes the five named arguments only: on every
/// calling convention gradbed targets (x86-64 System V and Windows, AArch64) a
/// variadic call passes its named arguments where a plain call does, and the callee
/// need not read the rest. The message is kept as written, `%` directives unexpanded.
type Fmi2Logger = unsafe extern "C" fn(
    env: *mut c_void,
    instance: *const c_char,
    status: Status,
    category: *const c_char,
    message: *const c_char,
);

/// `fmi2CallbackFunctions`.
#[repr(C)]
struct Fmi2CallbackFunctions {
    logger: Fmi2Logger,
    allocate_memory: unsafe extern "C" fn(nobj: usize, size: usize) -> *mut c_void,
    free_memory: unsafe extern "C" fn(obj: *mut c_void),
    step_finished: Option<unsafe extern "C" fn(env: *mut c_void, status: Status)>,
    component_environment: *mut c_void,
}

/// `fmi2Type`'s `fmi2CoSimulation`.
const FMI2_CO_SIMULATION: c_int = 1;

type Fmi2InstantiateFn = unsafe extern "C" fn(
    instance_name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    resource_location: *const c_char,
    functions: *const Fmi2CallbackFunctions,
    visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component;
type Fmi2ComponentFn = unsafe extern "C" fn(c: Fmi2Component) -> Status;
type Fmi2FreeFn = unsafe extern "C" fn(c: Fmi2Component);
type Fmi2SetupExperimentFn = unsafe extern "C" fn(
    c: Fmi2Component,
    tolerance_defined: Fmi2Boolean,
    tolerance: f64,
    start_time: f64,
    stop_time_defined: Fmi2Boolean,
    stop_time: f64,
) -> Status;
type Fmi2SetRealFn = unsafe extern "C" fn(c: Fmi2Component, vr: *const u32, nvr: usize, value: *const f64) -> Status;
type Fmi2GetRealFn = unsafe extern "C" fn(c: Fmi2Component, vr: *const u32, nvr: usize, value: *mut f64) -> Status;
type Fmi2SetIntFn = unsafe extern "C" fn(c: Fmi2Component, vr: *const u32, nvr: usize, value: *const c_int) -> Status;
type Fmi2DoStepFn = unsafe extern "C" fn(c: Fmi2Component, t: f64, h: f64, no_set_prior_state: Fmi2Boolean) -> Status;

/// The FMI 2.0 functions gradbed calls, from one loaded library.
struct Fmi2Functions {
    instantiate: Fmi2InstantiateFn,
    free_instance: Fmi2FreeFn,
    setup_experiment: Fmi2SetupExperimentFn,
    enter_initialization_mode: Fmi2ComponentFn,
    exit_initialization_mode: Fmi2ComponentFn,
    terminate: Fmi2ComponentFn,
    set_real: Fmi2SetRealFn,
    get_real: Fmi2GetRealFn,
    set_integer: Fmi2SetIntFn,
    set_boolean: Fmi2SetIntFn,
    do_step: Fmi2DoStepFn,
}

// ---------------------------------------------------------------------------------
// FMI 3.0 (fmi3FunctionTypes.h).

type Fmi3Instance = *mut c_void;

/// `fmi3LogMessageCallback` (not variadic: the message comes formatted).
type Fmi3LogMessage =
    unsafe extern "C" fn(env: *mut c_void, status: Status, category: *const c_char, message: *const c_char);

type Fmi3InstantiateCoSimulationFn = unsafe extern "C" fn(
    instance_name: *const c_char,
    instantiation_token: *const c_char,
    resource_path: *const c_char,
    visible: bool,
    logging_on: bool,
    event_mode_used: bool,
    early_return_allowed: bool,
    required_intermediate_variables: *const u32,
    n_required_intermediate_variables: usize,
    instance_environment: *mut c_void,
    log_message: Option<Fmi3LogMessage>,
    intermediate_update: *const c_void,
) -> Fmi3Instance;
type Fmi3InstanceFn = unsafe extern "C" fn(i: Fmi3Instance) -> Status;
type Fmi3FreeFn = unsafe extern "C" fn(i: Fmi3Instance);
type Fmi3EnterInitializationModeFn = unsafe extern "C" fn(
    i: Fmi3Instance,
    tolerance_defined: bool,
    tolerance: f64,
    start_time: f64,
    stop_time_defined: bool,
    stop_time: f64,
) -> Status;
type Fmi3SetFloat64Fn =
    unsafe extern "C" fn(i: Fmi3Instance, vr: *const u32, nvr: usize, values: *const f64, n_values: usize) -> Status;
type Fmi3GetFloat64Fn =
    unsafe extern "C" fn(i: Fmi3Instance, vr: *const u32, nvr: usize, values: *mut f64, n_values: usize) -> Status;
type Fmi3SetInt32Fn =
    unsafe extern "C" fn(i: Fmi3Instance, vr: *const u32, nvr: usize, values: *const i32, n_values: usize) -> Status;
type Fmi3SetBooleanFn =
    unsafe extern "C" fn(i: Fmi3Instance, vr: *const u32, nvr: usize, values: *const bool, n_values: usize) -> Status;
type Fmi3DoStepFn = unsafe extern "C" fn(
    i: Fmi3Instance,
    t: f64,
    h: f64,
    no_set_prior_state: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status;

/// The FMI 3.0 functions gradbed calls, from one loaded library.
struct Fmi3Functions {
    instantiate_co_simulation: Fmi3InstantiateCoSimulationFn,
    free_instance: Fmi3FreeFn,
    enter_initialization_mode: Fmi3EnterInitializationModeFn,
    exit_initialization_mode: Fmi3InstanceFn,
    terminate: Fmi3InstanceFn,
    set_float64: Fmi3SetFloat64Fn,
    get_float64: Fmi3GetFloat64Fn,
    set_int32: Fmi3SetInt32Fn,
    set_boolean: Fmi3SetBooleanFn,
    do_step: Fmi3DoStepFn,
}

// ---------------------------------------------------------------------------------
// The library.

enum Functions {
    V2(Fmi2Functions),
    V3(Fmi3Functions),
}

/// An FMU's shared library, opened, with the functions gradbed calls looked up.
pub(super) struct Binary {
    functions: Functions,
    /// Kept open while the functions above may be called (declared last: dropped last).
    _library: Library,
}

/// Looks up `name` in `library` as a value of type `T` (a function pointer type).
///
/// # Safety
/// `T` must be the C type of the function the library exports under `name`.
unsafe fn symbol<T: Copy>(library: &Library, name: &str) -> Result<T, String> {
    // SAFETY: the caller names the function's type; the pointer is copied out and used
    // only while `Binary` keeps the library open.
    unsafe { library.get::<T>(name.as_bytes()) }
        .map(|s| *s)
        .map_err(|_| format!("it does not export {name}, which every FMI co-simulation binary must"))
}

/// Whether a library failed to open for want of Python's C API (`undefined symbol:
/// _Py_NoneStruct`, `Py_Initialize`, ...): an FMU built by pythonfmu expects its host
/// process to carry Python, as a Python importer does.
fn needs_python(message: &str) -> bool {
    message.contains("undefined symbol: Py") || message.contains("undefined symbol: _Py")
}

/// Opens the FMU's shared library; when it needs Python's C API (a pythonfmu FMU:
/// [`needs_python`]), first loads the shared libpython of `python3` (or of
/// `$GRADBED_PYTHON`) with its symbols global, once per process, and opens it again.
fn open_library(path: &Path) -> Result<Library, String> {
    // SAFETY: opening a library runs its initializers: an FMU binary is code the user
    // asked gradbed to run, as an `exec:` controller is.
    let first = match unsafe { Library::new(path) } {
        Ok(library) => return Ok(library),
        Err(e) => e.to_string(),
    };
    if !needs_python(&first) {
        return Err(first);
    }
    python_runtime().map_err(|why| {
        format!("{first}: the FMU expects its host to provide Python (as FMUs built by pythonfmu do), and {why}")
    })?;
    // SAFETY: as above.
    unsafe { Library::new(path) }.map_err(|e| e.to_string())
}

/// The interpreter whose libpython a Python FMU gets: `$GRADBED_PYTHON`, else `python3`.
pub const PYTHON_VARIABLE: &str = "GRADBED_PYTHON";

/// Loads the shared libpython of [`PYTHON_VARIABLE`]'s interpreter with global symbols
/// (kept for the process's life), and sets its home to that interpreter's base prefix
/// (`Py_SetPythonHome`, where the library still has it) so the FMU's `Py_Initialize`
/// finds the same standard library; the first call does it, later ones return its
/// outcome.
fn python_runtime() -> Result<(), String> {
    static RUNTIME: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    RUNTIME
        .get_or_init(|| {
            let python = std::env::var_os(PYTHON_VARIABLE).unwrap_or_else(|| "python3".into());
            let shown = python.to_string_lossy().into_owned();
            let out = std::process::Command::new(&python)
                .args([
                    "-c",
                    "import os, sys, sysconfig\n\
                     v = sysconfig.get_config_var\n\
                     print(v('Py_ENABLE_SHARED') or 0)\n\
                     print(os.path.join(v('LIBDIR') or '', v('INSTSONAME') or ''))\n\
                     print(sys.base_prefix)",
                ])
                .output()
                .map_err(|e| format!("`{shown}` (set {PYTHON_VARIABLE} to pick an interpreter) cannot be run: {e}"))?;
            let text = String::from_utf8_lossy(&out.stdout).into_owned();
            let lines: Vec<&str> = text.lines().collect();
            let [shared, library, home] = lines[..] else {
                return Err(format!(
                    "`{shown}` did not say where its libpython is: {}",
                    String::from_utf8_lossy(&out.stderr).trim()
                ));
            };
            if shared.trim() != "1" {
                return Err(format!(
                    "`{shown}` ({home}) is built without a shared libpython (Py_ENABLE_SHARED = {shared}): set {PYTHON_VARIABLE} to an interpreter that has one"
                ));
            }
            // SAFETY: loading libpython runs its initializers, which only set up its
            // own state; its symbols are made global so the FMU's binary and the
            // extension modules Python loads resolve against it.
            let library = unsafe {
                libloading::os::unix::Library::open(
                    Some(library),
                    libloading::os::unix::RTLD_NOW | libloading::os::unix::RTLD_GLOBAL,
                )
            }
            .map_err(|e| format!("its libpython {library} (from `{shown}`) does not load: {e}"))?;
            // SAFETY: Py_SetPythonHome(const wchar_t *) is called before the FMU calls
            // Py_Initialize, with a string that lives for the process's life.
            unsafe {
                if let Ok(set_home) = library.get::<unsafe extern "C" fn(*const libc::wchar_t)>(b"Py_SetPythonHome") {
                    let wide: Vec<libc::wchar_t> =
                        home.chars().map(|c| c as libc::wchar_t).chain(std::iter::once(0)).collect();
                    set_home(Box::leak(wide.into_boxed_slice()).as_ptr());
                }
            }
            // Kept loaded: Python's state lives in it until the process ends.
            std::mem::forget(library);
            Ok(())
        })
        .clone()
}

impl Binary {
    /// Opens the shared library at `path` (FMI `version` 2 or 3) and looks up the
    /// functions gradbed calls.
    pub(super) fn open(path: &Path, version: u8) -> Result<Self, String> {
        // SAFETY: opening a library runs its initializers: an FMU binary is code the
        // user asked gradbed to run, as an `exec:` controller is.
        let library = open_library(path)?;
        let lib = &library;
        // SAFETY (each lookup): the types are the standard's signatures of the names.
        let functions = unsafe {
            if version == 2 {
                Functions::V2(Fmi2Functions {
                    instantiate: symbol(lib, "fmi2Instantiate")?,
                    free_instance: symbol(lib, "fmi2FreeInstance")?,
                    setup_experiment: symbol(lib, "fmi2SetupExperiment")?,
                    enter_initialization_mode: symbol(lib, "fmi2EnterInitializationMode")?,
                    exit_initialization_mode: symbol(lib, "fmi2ExitInitializationMode")?,
                    terminate: symbol(lib, "fmi2Terminate")?,
                    set_real: symbol(lib, "fmi2SetReal")?,
                    get_real: symbol(lib, "fmi2GetReal")?,
                    set_integer: symbol(lib, "fmi2SetInteger")?,
                    set_boolean: symbol(lib, "fmi2SetBoolean")?,
                    do_step: symbol(lib, "fmi2DoStep")?,
                })
            } else {
                Functions::V3(Fmi3Functions {
                    instantiate_co_simulation: symbol(lib, "fmi3InstantiateCoSimulation")?,
                    free_instance: symbol(lib, "fmi3FreeInstance")?,
                    enter_initialization_mode: symbol(lib, "fmi3EnterInitializationMode")?,
                    exit_initialization_mode: symbol(lib, "fmi3ExitInitializationMode")?,
                    terminate: symbol(lib, "fmi3Terminate")?,
                    set_float64: symbol(lib, "fmi3SetFloat64")?,
                    get_float64: symbol(lib, "fmi3GetFloat64")?,
                    set_int32: symbol(lib, "fmi3SetInt32")?,
                    set_boolean: symbol(lib, "fmi3SetBoolean")?,
                    do_step: symbol(lib, "fmi3DoStep")?,
                })
            }
        };
        Ok(Self {
            functions,
            _library: library,
        })
    }

    fn version(&self) -> u8 {
        match self.functions {
            Functions::V2(_) => 2,
            Functions::V3(_) => 3,
        }
    }
}

// ---------------------------------------------------------------------------------
// Logging.

/// What an instance's logger keeps: the last message of status Warning or worse.
#[derive(Default)]
struct LogBook {
    last: Mutex<Option<String>>,
}

impl LogBook {
    /// Keeps `message` (of `status`, in `category`) if it is a warning or worse.
    ///
    /// # Safety
    /// `category` and `message` are NULL or NUL-terminated strings.
    unsafe fn keep(&self, status: Status, category: *const c_char, message: *const c_char) {
        if status == STATUS_OK || message.is_null() {
            return;
        }
        let text = |p: *const c_char| -> String {
            if p.is_null() {
                String::new()
            } else {
                // SAFETY: the caller's promise.
                unsafe { CStr::from_ptr(p) }.to_string_lossy().trim().to_owned()
            }
        };
        let (category, message) = (text(category), text(message));
        let entry = if category.is_empty() {
            message
        } else {
            format!("[{category}] {message}")
        };
        *self.last.lock().unwrap_or_else(|e| e.into_inner()) = Some(entry);
    }

    /// The last message kept, taken.
    fn take(&self) -> Option<String> {
        self.last.lock().unwrap_or_else(|e| e.into_inner()).take()
    }
}

/// FMI 2.0's logger: the environment is the instance's [`LogBook`].
unsafe extern "C" fn fmi2_logger(
    env: *mut c_void,
    _instance: *const c_char,
    status: Status,
    category: *const c_char,
    message: *const c_char,
) {
    // SAFETY: FMI 3.0's callback takes the same environment and strings.
    unsafe { fmi3_log_message(env, status, category, message) }
}

/// FMI 3.0's log-message callback: the environment is the instance's [`LogBook`].
unsafe extern "C" fn fmi3_log_message(
    env: *mut c_void,
    status: Status,
    category: *const c_char,
    message: *const c_char,
) {
    if env.is_null() {
        return;
    }
    // SAFETY: `env` is the `LogBook` the instance was given, alive while it is; the
    // strings are the standard's NUL-terminated strings.
    unsafe { (*(env as *const LogBook)).keep(status, category, message) }
}

/// FMI 2.0's `allocateMemory`: `calloc`, as the standard asks.
unsafe extern "C" fn fmi2_allocate(nobj: usize, size: usize) -> *mut c_void {
    // SAFETY: calloc accepts any sizes (NULL when it cannot allocate).
    unsafe { libc::calloc(nobj, size) }
}

/// FMI 2.0's `freeMemory`: `free`.
unsafe extern "C" fn fmi2_free(obj: *mut c_void) {
    // SAFETY: the FMU frees only what `fmi2_allocate` gave it (or NULL).
    unsafe { libc::free(obj) }
}

// ---------------------------------------------------------------------------------
// An instance.

/// What an instance is started with.
pub(super) struct Start<'a> {
    /// The instance's name.
    pub instance_name: &'a str,
    /// FMI 2.0's `guid` or FMI 3.0's `instantiationToken`.
    pub token: &'a str,
    /// The unpacked archive's `resources` folder (it need not exist).
    pub resources: &'a Path,
    /// Set before initialization: value reference, name, value.
    pub parameters: &'a [(u32, String, ParamValue)],
}

/// A parameter's value, of the variable's type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum ParamValue {
    /// FMI 2.0 Real, FMI 3.0 Float64.
    Real(f64),
    /// FMI 2.0 Integer, FMI 3.0 Int32.
    Integer(i32),
    /// Boolean.
    Boolean(bool),
}

/// A live co-simulation instance of a [`Binary`] (freed when dropped).
pub(super) struct Instance {
    binary: Arc<Binary>,
    handle: *mut c_void,
    /// What the FMU may hold pointers to while the instance lives.
    _name: CString,
    _token: CString,
    _resources: CString,
    _callbacks: Option<Box<Fmi2CallbackFunctions>>,
    log: Box<LogBook>,
    /// Set after a Fatal status, when the standard allows no further call (not even
    /// the free).
    dead: bool,
}

// SAFETY: an instance is used by one thread at a time (its controller's), which the
// standard allows; its pointers are to memory it owns or the FMU's.
unsafe impl Send for Instance {}

/// FMI 2.0's `fmuResourceLocation`: a `file:` URI of the folder, percent-encoded.
fn file_uri(dir: &Path) -> String {
    let mut uri = String::from("file://");
    for &b in dir.to_string_lossy().as_bytes() {
        if b.is_ascii_alphanumeric() || b"/-._~".contains(&b) {
            uri.push(char::from(b));
        } else {
            uri.push_str(&format!("%{b:02X}"));
        }
    }
    if !uri.ends_with('/') {
        uri.push('/');
    }
    uri
}

fn c_string(what: &str, s: &str) -> Result<CString, String> {
    CString::new(s).map_err(|_| format!("the {what} `{s}` holds a NUL byte"))
}

impl Instance {
    /// Instantiates `binary` for co-simulation, sets the parameters and initializes
    /// the instance at t = 0.
    pub(super) fn start(binary: &Arc<Binary>, start: &Start<'_>) -> Result<Self, String> {
        let version = binary.version();
        let name = c_string("instance name", start.instance_name)?;
        let token = c_string(if version == 2 { "guid" } else { "instantiationToken" }, start.token)?;
        let log = Box::<LogBook>::default();
        let env = &*log as *const LogBook as *mut c_void;
        let (resources, callbacks, handle) = match &binary.functions {
            Functions::V2(f) => {
                let resources = c_string("resource location", &file_uri(start.resources))?;
                let callbacks = Box::new(Fmi2CallbackFunctions {
                    logger: fmi2_logger,
                    allocate_memory: fmi2_allocate,
                    free_memory: fmi2_free,
                    step_finished: None,
                    component_environment: env,
                });
                // SAFETY: every pointer is to a NUL-terminated string or the callbacks,
                // all owned by the instance for its life.
                let handle = unsafe {
                    (f.instantiate)(
                        name.as_ptr(),
                        FMI2_CO_SIMULATION,
                        token.as_ptr(),
                        resources.as_ptr(),
                        &*callbacks,
                        0,
                        0,
                    )
                };
                (resources, Some(callbacks), handle)
            }
            Functions::V3(f) => {
                let mut path = start.resources.to_string_lossy().into_owned();
                if !path.ends_with(std::path::MAIN_SEPARATOR) {
                    path.push(std::path::MAIN_SEPARATOR);
                }
                let resources = c_string("resource path", &path)?;
                // SAFETY: as above; no intermediate variables are requested.
                let handle = unsafe {
                    (f.instantiate_co_simulation)(
                        name.as_ptr(),
                        token.as_ptr(),
                        resources.as_ptr(),
                        false,
                        false,
                        false,
                        false,
                        std::ptr::null(),
                        0,
                        env,
                        Some(fmi3_log_message),
                        std::ptr::null(),
                    )
                };
                (resources, None, handle)
            }
        };
        if handle.is_null() {
            let function = if version == 2 {
                "fmi2Instantiate"
            } else {
                "fmi3InstantiateCoSimulation"
            };
            let logged = log
                .take()
                .map_or_else(String::new, |m| format!(" (the FMU logged: {m})"));
            return Err(format!("{function} failed: it returned NULL{logged}"));
        }
        let mut instance = Self {
            binary: binary.clone(),
            handle,
            _name: name,
            _token: token,
            _resources: resources,
            _callbacks: callbacks,
            log,
            dead: false,
        };
        for (vr, name, value) in start.parameters {
            instance
                .set_parameter(*vr, *value)
                .map_err(|e| format!("setting parameter `{name}`: {e}"))?;
        }
        instance.initialize()?;
        Ok(instance)
    }

    /// `Ok` for OK and Warning; else the function, the status and the last message the
    /// FMU logged.
    fn check(&mut self, function: &str, status: Status) -> Result<(), String> {
        if status == STATUS_OK || status == STATUS_WARNING {
            return Ok(());
        }
        if status == STATUS_FATAL {
            self.dead = true;
        }
        let logged = self
            .log
            .take()
            .map_or_else(String::new, |m| format!(" (the FMU logged: {m})"));
        Err(format!(
            "{function} returned {}{logged}",
            status_name(self.binary.version(), status)
        ))
    }

    fn set_parameter(&mut self, vr: u32, value: ParamValue) -> Result<(), String> {
        let h = self.handle;
        let vr = [vr];
        // SAFETY (each call): one value reference and one value of its type.
        let (function, status) = match (&self.binary.functions, value) {
            (Functions::V2(f), ParamValue::Real(x)) => ("fmi2SetReal", unsafe { (f.set_real)(h, vr.as_ptr(), 1, &x) }),
            (Functions::V2(f), ParamValue::Integer(n)) => {
                let n: c_int = n;
                ("fmi2SetInteger", unsafe { (f.set_integer)(h, vr.as_ptr(), 1, &n) })
            }
            (Functions::V2(f), ParamValue::Boolean(b)) => {
                let b = Fmi2Boolean::from(b);
                ("fmi2SetBoolean", unsafe { (f.set_boolean)(h, vr.as_ptr(), 1, &b) })
            }
            (Functions::V3(f), ParamValue::Real(x)) => {
                ("fmi3SetFloat64", unsafe { (f.set_float64)(h, vr.as_ptr(), 1, &x, 1) })
            }
            (Functions::V3(f), ParamValue::Integer(n)) => {
                ("fmi3SetInt32", unsafe { (f.set_int32)(h, vr.as_ptr(), 1, &n, 1) })
            }
            (Functions::V3(f), ParamValue::Boolean(b)) => {
                ("fmi3SetBoolean", unsafe { (f.set_boolean)(h, vr.as_ptr(), 1, &b, 1) })
            }
        };
        self.check(function, status)
    }

    /// Initializes at t = 0 with no stop time and no tolerance.
    fn initialize(&mut self) -> Result<(), String> {
        let h = self.handle;
        match &self.binary.functions {
            Functions::V2(f) => {
                let (setup, enter, exit) = (
                    f.setup_experiment,
                    f.enter_initialization_mode,
                    f.exit_initialization_mode,
                );
                // SAFETY (each call): a live instance.
                let s = unsafe { setup(h, 0, 0.0, 0.0, 0, 0.0) };
                self.check("fmi2SetupExperiment", s)?;
                let s = unsafe { enter(h) };
                self.check("fmi2EnterInitializationMode", s)?;
                let s = unsafe { exit(h) };
                self.check("fmi2ExitInitializationMode", s)
            }
            Functions::V3(f) => {
                let (enter, exit) = (f.enter_initialization_mode, f.exit_initialization_mode);
                // SAFETY (each call): a live instance.
                let s = unsafe { enter(h, false, 0.0, 0.0, false, 0.0) };
                self.check("fmi3EnterInitializationMode", s)?;
                let s = unsafe { exit(h) };
                self.check("fmi3ExitInitializationMode", s)
            }
        }
    }

    /// Sets the inputs, steps from `t_s` over `dt_s`, reads the outputs.
    pub(super) fn step(
        &mut self,
        in_vrs: &[u32],
        inputs: &[f64],
        t_s: f64,
        dt_s: f64,
        out_vrs: &[u32],
        outputs: &mut [f64],
    ) -> Result<(), String> {
        assert_eq!(in_vrs.len(), inputs.len(), "one value per input");
        assert_eq!(out_vrs.len(), outputs.len(), "one slot per output");
        let h = self.handle;
        match &self.binary.functions {
            Functions::V2(f) => {
                let (set, step, get) = (f.set_real, f.do_step, f.get_real);
                if !in_vrs.is_empty() {
                    // SAFETY: as many values as value references.
                    let s = unsafe { set(h, in_vrs.as_ptr(), in_vrs.len(), inputs.as_ptr()) };
                    self.check("fmi2SetReal", s)?;
                }
                // SAFETY: a live, initialized instance.
                let s = unsafe { step(h, t_s, dt_s, 1) };
                self.check("fmi2DoStep", s)?;
                // SAFETY: as many slots as value references.
                let s = unsafe { get(h, out_vrs.as_ptr(), out_vrs.len(), outputs.as_mut_ptr()) };
                self.check("fmi2GetReal", s)
            }
            Functions::V3(f) => {
                let (set, step, get) = (f.set_float64, f.do_step, f.get_float64);
                if !in_vrs.is_empty() {
                    // SAFETY: as many values as value references (scalars).
                    let s = unsafe { set(h, in_vrs.as_ptr(), in_vrs.len(), inputs.as_ptr(), inputs.len()) };
                    self.check("fmi3SetFloat64", s)?;
                }
                let (mut event, mut terminate, mut early, mut last_s) = (false, false, false, t_s);
                // SAFETY: a live, initialized instance; the four outputs are locals.
                let s = unsafe { step(h, t_s, dt_s, true, &mut event, &mut terminate, &mut early, &mut last_s) };
                self.check("fmi3DoStep", s)?;
                if terminate {
                    return Err(format!(
                        "fmi3DoStep asked to terminate the simulation (last successful time {last_s} s)"
                    ));
                }
                // SAFETY: as many slots as value references (scalars).
                let s = unsafe { get(h, out_vrs.as_ptr(), out_vrs.len(), outputs.as_mut_ptr(), outputs.len()) };
                self.check("fmi3GetFloat64", s)
            }
        }
    }

    /// Terminates a healthy instance (it is freed when dropped).
    pub(super) fn terminate(&mut self) {
        if self.dead {
            return;
        }
        let h = self.handle;
        // SAFETY: a live instance.
        let status = match &self.binary.functions {
            Functions::V2(f) => unsafe { (f.terminate)(h) },
            Functions::V3(f) => unsafe { (f.terminate)(h) },
        };
        if status == STATUS_FATAL {
            self.dead = true;
        }
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if self.dead {
            // After fmi2Fatal/fmi3Fatal the standard allows no call at all: the
            // instance's memory is left to the process's end.
            return;
        }
        let h = self.handle;
        // SAFETY: a live instance, freed once; nothing uses it after.
        match &self.binary.functions {
            Functions::V2(f) => unsafe { (f.free_instance)(h) },
            Functions::V3(f) => unsafe { (f.free_instance)(h) },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses_are_named_as_the_standard_names_them() {
        assert_eq!(status_name(2, 3), "fmi2Error");
        assert_eq!(status_name(3, 2), "fmi3Discard");
        assert_eq!(status_name(2, 5), "fmi2Pending");
        assert_eq!(status_name(3, 5), "status 5 (not an fmi3Status)");
    }

    #[test]
    fn the_resource_location_is_a_percent_encoded_file_uri_of_the_folder() {
        assert_eq!(
            file_uri(Path::new("/tmp/gradbed-fmu x/res%ources")),
            "file:///tmp/gradbed-fmu%20x/res%25ources/"
        );
    }

    #[test]
    fn the_logger_keeps_the_last_warning_or_worse() {
        let book = LogBook::default();
        let (cat, ok, bad) = (c"logStatusError", c"fine", c"division by zero");
        // SAFETY: NUL-terminated literals.
        unsafe {
            fmi3_log_message(
                &book as *const LogBook as *mut c_void,
                STATUS_OK,
                cat.as_ptr(),
                ok.as_ptr(),
            );
            assert_eq!(book.take(), None);
            fmi2_logger(
                &book as *const LogBook as *mut c_void,
                std::ptr::null(),
                3,
                cat.as_ptr(),
                bad.as_ptr(),
            );
        }
        assert_eq!(book.take().as_deref(), Some("[logStatusError] division by zero"));
        assert_eq!(book.take(), None);
    }
}
