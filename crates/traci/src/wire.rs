//! TraCI's byte encoding, with no socket: the constants pherl uses, typed values, the
//! framing of commands into a message and the parsing of SUMO's replies (status blocks,
//! variable responses, subscription results).
//!
//! The layout (SUMO's `traci/connection.py`, `storage.py`, the TraCI protocol page):
//! all integers and doubles are big-endian; a string is an `i32` byte count then UTF-8;
//! a message is an `i32` total length (these 4 bytes included) followed by commands; a
//! command is `u8 length` (itself and the id included) or, when longer than 255, `u8 0`
//! then `i32 length`, then the `u8` command id and its content. Every command of a
//! request is answered by a status block (`length, id, result u8, description string`),
//! for a get or a step followed by the response itself.

use crate::error::{Result, TraciError};

/// Command ids and variable ids (SUMO's `traci/constants.py`).
#[allow(missing_docs)]
pub mod id {
    pub const CMD_GETVERSION: u8 = 0x00;
    pub const CMD_SIMSTEP: u8 = 0x02;
    pub const CMD_CLOSE: u8 = 0x7f;
    pub const CMD_GET_TL_VARIABLE: u8 = 0xa2;
    pub const CMD_SET_TL_VARIABLE: u8 = 0xc2;
    pub const CMD_GET_VEHICLE_VARIABLE: u8 = 0xa4;
    pub const CMD_SET_VEHICLE_VARIABLE: u8 = 0xc4;
    pub const CMD_SUBSCRIBE_VEHICLE_VARIABLE: u8 = 0xd4;
    pub const CMD_GET_SIM_VARIABLE: u8 = 0xab;
    pub const CMD_SUBSCRIBE_SIM_VARIABLE: u8 = 0xdb;
    /// A get's response id is its command id + 0x10, a subscription's too.
    pub const RESPONSE_OFFSET: u8 = 0x10;

    pub const TYPE_POSITION_2D: u8 = 0x01;
    pub const TYPE_POSITION_3D: u8 = 0x03;
    pub const TYPE_POLYGON: u8 = 0x06;
    pub const TYPE_UBYTE: u8 = 0x07;
    pub const TYPE_BYTE: u8 = 0x08;
    pub const TYPE_INTEGER: u8 = 0x09;
    pub const TYPE_DOUBLE: u8 = 0x0b;
    pub const TYPE_STRING: u8 = 0x0c;
    pub const TYPE_STRINGLIST: u8 = 0x0e;
    pub const TYPE_COMPOUND: u8 = 0x0f;
    pub const TYPE_DOUBLELIST: u8 = 0x10;
    pub const TYPE_COLOR: u8 = 0x11;

    pub const RTYPE_OK: u8 = 0x00;
    pub const RTYPE_NOTIMPLEMENTED: u8 = 0x01;
    pub const RTYPE_ERR: u8 = 0xff;

    /// "From the start" / "to the end" of a subscription's interval.
    pub const INVALID_DOUBLE_VALUE: f64 = -1073741824.0;

    pub const ID_LIST: u8 = 0x00;
    pub const ID_COUNT: u8 = 0x01;
    // Vehicle variables.
    pub const VAR_SPEED: u8 = 0x40;
    pub const VAR_POSITION: u8 = 0x42;
    pub const VAR_ROAD_ID: u8 = 0x50;
    pub const VAR_LANE_ID: u8 = 0x51;
    pub const VAR_LANE_INDEX: u8 = 0x52;
    pub const VAR_LANEPOSITION: u8 = 0x56;
    pub const VAR_LEADER: u8 = 0x68;
    pub const VAR_NEIGHBORS: u8 = 0xbf;
    pub const VAR_SPEEDSETMODE: u8 = 0xb3;
    pub const VAR_LANECHANGE_MODE: u8 = 0xb6;
    pub const CMD_CHANGELANE: u8 = 0x13;
    pub const CMD_SLOWDOWN: u8 = 0x14;
    // Simulation variables.
    pub const VAR_TIME: u8 = 0x66;
    pub const VAR_LOADED_VEHICLES_IDS: u8 = 0x72;
    pub const VAR_DEPARTED_VEHICLES_IDS: u8 = 0x74;
    pub const VAR_ARRIVED_VEHICLES_IDS: u8 = 0x7a;
    pub const VAR_MIN_EXPECTED_VEHICLES: u8 = 0x7d;
    pub const VAR_PENDING_VEHICLES: u8 = 0x94;
    // Traffic-light variables.
    pub const TL_RED_YELLOW_GREEN_STATE: u8 = 0x20;
    pub const TL_PHASE_INDEX: u8 = 0x22;
    pub const TL_CURRENT_PHASE: u8 = 0x28;
}

/// A typed TraCI value (type byte, then the value).
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// `TYPE_UBYTE`.
    UByte(u8),
    /// `TYPE_BYTE`.
    Byte(i8),
    /// `TYPE_INTEGER`.
    Int(i32),
    /// `TYPE_DOUBLE`.
    Double(f64),
    /// `TYPE_STRING`.
    Str(String),
    /// `TYPE_STRINGLIST`.
    StrList(Vec<String>),
    /// `TYPE_DOUBLELIST`.
    DoubleList(Vec<f64>),
    /// `POSITION_2D` (x, y).
    Pos2D(f64, f64),
    /// `POSITION_3D` (x, y, z).
    Pos3D(f64, f64, f64),
    /// `TYPE_COLOR` (r, g, b, a).
    Color([u8; 4]),
    /// `TYPE_POLYGON`.
    Polygon(Vec<(f64, f64)>),
    /// `TYPE_COMPOUND`: its items, each typed.
    Compound(Vec<Value>),
}

impl Value {
    /// The TraCI type name (for error messages).
    pub fn type_name(&self) -> &'static str {
        match self {
            Value::UByte(_) => "ubyte",
            Value::Byte(_) => "byte",
            Value::Int(_) => "int",
            Value::Double(_) => "double",
            Value::Str(_) => "string",
            Value::StrList(_) => "string list",
            Value::DoubleList(_) => "double list",
            Value::Pos2D(..) => "2D position",
            Value::Pos3D(..) => "3D position",
            Value::Color(_) => "color",
            Value::Polygon(_) => "polygon",
            Value::Compound(_) => "compound",
        }
    }

    /// Appends the value, type byte first.
    pub fn write(&self, w: &mut Vec<u8>) {
        use id::*;
        match self {
            Value::UByte(v) => {
                w.push(TYPE_UBYTE);
                w.push(*v);
            }
            Value::Byte(v) => {
                w.push(TYPE_BYTE);
                w.push(*v as u8);
            }
            Value::Int(v) => {
                w.push(TYPE_INTEGER);
                put_i32(w, *v);
            }
            Value::Double(v) => {
                w.push(TYPE_DOUBLE);
                put_f64(w, *v);
            }
            Value::Str(s) => {
                w.push(TYPE_STRING);
                put_str(w, s);
            }
            Value::StrList(l) => {
                w.push(TYPE_STRINGLIST);
                put_len(w, l.len());
                for s in l {
                    put_str(w, s);
                }
            }
            Value::DoubleList(l) => {
                w.push(TYPE_DOUBLELIST);
                put_len(w, l.len());
                for x in l {
                    put_f64(w, *x);
                }
            }
            Value::Pos2D(x, y) => {
                w.push(TYPE_POSITION_2D);
                put_f64(w, *x);
                put_f64(w, *y);
            }
            Value::Pos3D(x, y, z) => {
                w.push(TYPE_POSITION_3D);
                put_f64(w, *x);
                put_f64(w, *y);
                put_f64(w, *z);
            }
            Value::Color(c) => {
                w.push(TYPE_COLOR);
                w.extend_from_slice(c);
            }
            Value::Polygon(p) => {
                w.push(TYPE_POLYGON);
                if p.len() <= 255 {
                    w.push(p.len() as u8);
                } else {
                    w.push(0);
                    put_len(w, p.len());
                }
                for (x, y) in p {
                    put_f64(w, *x);
                    put_f64(w, *y);
                }
            }
            Value::Compound(items) => {
                w.push(TYPE_COMPOUND);
                put_len(w, items.len());
                for v in items {
                    v.write(w);
                }
            }
        }
    }
}

/// Appends a big-endian `i32`.
pub fn put_i32(w: &mut Vec<u8>, v: i32) {
    w.extend_from_slice(&v.to_be_bytes());
}

/// Appends a big-endian `f64`.
pub fn put_f64(w: &mut Vec<u8>, v: f64) {
    w.extend_from_slice(&v.to_be_bytes());
}

/// Appends a count as `i32` (saturating: no TraCI list comes near 2³¹ items).
fn put_len(w: &mut Vec<u8>, n: usize) {
    put_i32(w, i32::try_from(n).unwrap_or(i32::MAX));
}

/// Appends a string: `i32` byte count, then UTF-8.
pub fn put_str(w: &mut Vec<u8>, s: &str) {
    put_len(w, s.len());
    w.extend_from_slice(s.as_bytes());
}

/// Appends one command (`id` and `content`) with its length prefix, short or extended.
pub fn put_command(w: &mut Vec<u8>, id: u8, content: &[u8]) {
    let len = content.len() + 2;
    if len <= 255 {
        w.push(len as u8);
    } else {
        w.push(0);
        put_len(w, len + 4);
    }
    w.push(id);
    w.extend_from_slice(content);
}

/// A whole message: the `i32` total length, then `commands` (already framed).
pub fn message(commands: &[u8]) -> Vec<u8> {
    let mut m = Vec::with_capacity(commands.len() + 4);
    put_len(&mut m, commands.len() + 4);
    m.extend_from_slice(commands);
    m
}

/// The content of a get or set command: variable, object id, then the typed parameters.
pub fn var_content(var: u8, object: &str, params: &[Value]) -> Vec<u8> {
    let mut c = vec![var];
    put_str(&mut c, object);
    for p in params {
        p.write(&mut c);
    }
    c
}

/// The content of a variable subscription of `object` for the whole run: begin and end
/// (`INVALID_DOUBLE_VALUE`: from now, to the end), the object, then each variable with its
/// optional typed parameter (`VAR_LEADER` takes the look-ahead distance).
pub fn subscribe_content(object: &str, vars: &[(u8, Option<Value>)]) -> Vec<u8> {
    let mut c = Vec::new();
    put_f64(&mut c, id::INVALID_DOUBLE_VALUE);
    put_f64(&mut c, id::INVALID_DOUBLE_VALUE);
    put_str(&mut c, object);
    c.push(vars.len().min(255) as u8);
    for (v, p) in vars {
        c.push(*v);
        if let Some(p) = p {
            p.write(&mut c);
        }
    }
    c
}

/// A reader over one reply message (its body, without the 4 length bytes). Every error
/// names `command`.
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    command: &'a str,
}

impl<'a> Reader<'a> {
    /// Reads `buf`, the reply to `command`.
    pub fn new(buf: &'a [u8], command: &'a str) -> Self {
        Reader {
            buf,
            pos: 0,
            command,
        }
    }

    /// A protocol error naming the command.
    pub fn error(&self, detail: impl Into<String>) -> TraciError {
        TraciError::Protocol {
            command: self.command.to_string(),
            detail: format!(
                "{} (at byte {} of {})",
                detail.into(),
                self.pos,
                self.buf.len()
            ),
        }
    }

    /// Bytes left.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        if self.remaining() < n {
            return Err(self.error(format!("reply ends early: {n} more bytes expected")));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    /// One byte.
    pub fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }

    /// A big-endian `i32`.
    pub fn i32(&mut self) -> Result<i32> {
        let b = self.take(4)?;
        Ok(i32::from_be_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// A big-endian `f64`.
    pub fn f64(&mut self) -> Result<f64> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(f64::from_be_bytes(a))
    }

    /// A count (`i32`, never negative).
    fn count(&mut self) -> Result<usize> {
        let n = self.i32()?;
        usize::try_from(n).map_err(|_| self.error(format!("negative count {n}")))
    }

    /// A string.
    pub fn string(&mut self) -> Result<String> {
        let n = self.count()?;
        let b = self.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|_| self.error("a string is not UTF-8"))
    }

    /// A command's length prefix (short or extended); returns the bytes that follow it
    /// up to the command's end.
    pub fn command_length(&mut self) -> Result<usize> {
        let short = self.u8()?;
        let (len, prefix) = if short > 0 {
            (short as usize, 1)
        } else {
            (self.count()?, 5)
        };
        len.checked_sub(prefix)
            .ok_or_else(|| self.error(format!("command length {len} is shorter than its prefix")))
    }

    /// A typed value.
    pub fn value(&mut self) -> Result<Value> {
        use id::*;
        let t = self.u8()?;
        Ok(match t {
            TYPE_UBYTE => Value::UByte(self.u8()?),
            TYPE_BYTE => Value::Byte(self.u8()? as i8),
            TYPE_INTEGER => Value::Int(self.i32()?),
            TYPE_DOUBLE => Value::Double(self.f64()?),
            TYPE_STRING => Value::Str(self.string()?),
            TYPE_STRINGLIST => {
                let n = self.count()?;
                let mut l = Vec::with_capacity(n.min(self.remaining() / 4));
                for _ in 0..n {
                    l.push(self.string()?);
                }
                Value::StrList(l)
            }
            TYPE_DOUBLELIST => {
                let n = self.count()?;
                let mut l = Vec::with_capacity(n.min(self.remaining() / 8));
                for _ in 0..n {
                    l.push(self.f64()?);
                }
                Value::DoubleList(l)
            }
            TYPE_POSITION_2D => Value::Pos2D(self.f64()?, self.f64()?),
            TYPE_POSITION_3D => Value::Pos3D(self.f64()?, self.f64()?, self.f64()?),
            TYPE_COLOR => {
                let b = self.take(4)?;
                Value::Color([b[0], b[1], b[2], b[3]])
            }
            TYPE_POLYGON => {
                let short = self.u8()?;
                let n = if short > 0 {
                    short as usize
                } else {
                    self.count()?
                };
                let mut p = Vec::with_capacity(n.min(self.remaining() / 16));
                for _ in 0..n {
                    p.push((self.f64()?, self.f64()?));
                }
                Value::Polygon(p)
            }
            TYPE_COMPOUND => {
                let n = self.count()?;
                let mut items = Vec::with_capacity(n.min(self.remaining()));
                for _ in 0..n {
                    items.push(self.value()?);
                }
                Value::Compound(items)
            }
            other => return Err(self.error(format!("unknown value type 0x{other:02x}"))),
        })
    }

    /// The status block of command `expect`: `Ok` when SUMO accepted it, else
    /// [`TraciError::Refused`] with SUMO's message.
    pub fn status(&mut self, expect: u8) -> Result<()> {
        let len = self.command_length()?;
        let start = self.pos;
        let id = self.u8()?;
        let result = self.u8()?;
        let message = self.string()?;
        if self.pos - start != len {
            return Err(self.error(format!(
                "status block of {} bytes, its length says {len}",
                self.pos - start
            )));
        }
        if id != expect {
            return Err(self.error(format!(
                "status for command 0x{id:02x}, expected 0x{expect:02x}"
            )));
        }
        let status = match result {
            id::RTYPE_OK => return Ok(()),
            id::RTYPE_NOTIMPLEMENTED => "not implemented",
            id::RTYPE_ERR => "error",
            _ => "unknown status",
        };
        Err(TraciError::Refused {
            command: self.command.to_string(),
            status,
            message,
        })
    }

    /// The response of a get (`cmd` + 0x10) for `var` of `object`: the value.
    pub fn get_response(&mut self, cmd: u8, var: u8, object: &str) -> Result<Value> {
        self.get_response_with(cmd, var, object, Reader::value)
    }

    /// The same, the value read by `read` (for the few variables whose encoding is not a
    /// plain typed value, such as `VAR_NEIGHBORS`).
    pub fn get_response_with<T>(
        &mut self,
        cmd: u8,
        var: u8,
        object: &str,
        read: impl FnOnce(&mut Self) -> Result<T>,
    ) -> Result<T> {
        let len = self.command_length()?;
        let start = self.pos;
        let resp = self.u8()?;
        let v = self.u8()?;
        let obj = self.string()?;
        if resp != cmd.wrapping_add(id::RESPONSE_OFFSET) || v != var || obj != object {
            return Err(self.error(format!(
                "answer 0x{resp:02x}/0x{v:02x}/`{obj}` for 0x{cmd:02x}/0x{var:02x}/`{object}`"
            )));
        }
        let value = read(self)?;
        if self.pos - start != len {
            return Err(self.error(format!(
                "response of {} bytes, its length says {len}",
                self.pos - start
            )));
        }
        Ok(value)
    }

    /// `VAR_NEIGHBORS`' value: `TYPE_COMPOUND`, an `i32` count, then per neighbour an
    /// untyped string (its id) and an untyped double (the gap), as SUMO's `traci`
    /// package reads it (`_readNeighbors`).
    pub fn neighbors(&mut self) -> Result<Vec<(String, f64)>> {
        let t = self.u8()?;
        if t != id::TYPE_COMPOUND {
            return Err(self.error(format!("neighbours of type 0x{t:02x}, not a compound")));
        }
        let n = self.count()?;
        let mut out = Vec::with_capacity(n.min(self.remaining() / 12));
        for _ in 0..n {
            out.push((self.string()?, self.f64()?));
        }
        Ok(out)
    }

    /// One variable-subscription result (after a step, or right after subscribing).
    pub fn subscription(&mut self) -> Result<Subscription> {
        let len = self.command_length()?;
        let start = self.pos;
        let response = self.u8()?;
        // Context subscriptions (0x90..=0x9f, 0xb0.. are gets) carry a domain byte and a
        // list of objects: pherl never subscribes to them.
        let object = self.string()?;
        let n = self.u8()?;
        let mut vars = Vec::with_capacity(n as usize);
        for _ in 0..n {
            let var = self.u8()?;
            let status = self.u8()?;
            let value = self.value()?;
            if status == id::RTYPE_OK {
                vars.push((var, Ok(value)));
            } else {
                let msg = match value {
                    Value::Str(s) => s,
                    other => format!("(a {} instead of a message)", other.type_name()),
                };
                vars.push((var, Err(msg)));
            }
        }
        if self.pos - start != len {
            return Err(self.error(format!(
                "subscription result of {} bytes, its length says {len}",
                self.pos - start
            )));
        }
        Ok(Subscription {
            response,
            object,
            vars,
        })
    }
}

/// One subscription result: the response id (the subscribe command + 0x10), the object
/// and per variable its value or SUMO's error message.
#[derive(Clone, Debug, PartialEq)]
pub struct Subscription {
    /// Response id (`0xe4` for a vehicle, `0xeb` for the simulation).
    pub response: u8,
    /// The object's id.
    pub object: String,
    /// Per variable id: the value, or SUMO's message when it could not give one.
    pub vars: Vec<(u8, std::result::Result<Value, String>)>,
}

impl Subscription {
    /// The value of variable `var`, or `None`.
    pub fn get(&self, var: u8) -> Option<&Value> {
        self.vars
            .iter()
            .find(|(v, _)| *v == var)
            .and_then(|(_, r)| r.as_ref().ok())
    }
}

#[cfg(test)]
mod tests {
    //! Bytes written out by hand from the protocol's layout (module doc), not from this
    //! module's own output.
    use super::*;

    #[test]
    fn get_version_request() {
        let mut c = Vec::new();
        put_command(&mut c, id::CMD_GETVERSION, &[]);
        // length 6 = 4 + (len 2, id 0x00)
        assert_eq!(message(&c), [0, 0, 0, 6, 2, 0x00]);
    }

    #[test]
    fn simulation_step_request() {
        let mut c = Vec::new();
        let mut content = Vec::new();
        put_f64(&mut content, 0.0);
        put_command(&mut c, id::CMD_SIMSTEP, &content);
        assert_eq!(message(&c), [0, 0, 0, 14, 10, 0x02, 0, 0, 0, 0, 0, 0, 0, 0]);
    }

    #[test]
    fn change_lane_request() {
        // changeLane("v0", 1, 2.0): set vehicle 0xc4, var 0x13, "v0",
        // compound of 2: byte 1, double 2.0 (0x4000000000000000).
        let content = var_content(
            id::CMD_CHANGELANE,
            "v0",
            &[Value::Compound(vec![Value::Byte(1), Value::Double(2.0)])],
        );
        let mut c = Vec::new();
        put_command(&mut c, id::CMD_SET_VEHICLE_VARIABLE, &content);
        let want: Vec<u8> = vec![
            0, 0, 0, 29, // message length
            25, 0xc4, // command length, id
            0x13, 0, 0, 0, 2, b'v', b'0', // var, object
            0x0f, 0, 0, 0, 2, // compound, 2 items
            0x08, 1, // byte 1
            0x0b, 0x40, 0, 0, 0, 0, 0, 0, 0, // double 2.0
        ];
        assert_eq!(message(&c), want);
    }

    #[test]
    fn set_speed_mode_request() {
        let content = var_content(id::VAR_SPEEDSETMODE, "a", &[Value::Int(31)]);
        let mut c = Vec::new();
        put_command(&mut c, id::CMD_SET_VEHICLE_VARIABLE, &content);
        assert_eq!(c, [13, 0xc4, 0xb3, 0, 0, 0, 1, b'a', 0x09, 0, 0, 0, 31]);
    }

    #[test]
    fn long_commands_use_the_extended_length() {
        let id_300 = "x".repeat(300);
        let content = var_content(id::VAR_SPEED, &id_300, &[]);
        let mut c = Vec::new();
        put_command(&mut c, id::CMD_GET_VEHICLE_VARIABLE, &content);
        // 0, then i32 length = 1 + 4 + 1 + (1 + 4 + 300) = 311, then the id.
        assert_eq!(&c[..7], &[0, 0, 0, 0x01, 0x37, 0xa4, 0x40]);
        assert_eq!(c.len(), 311);
        let mut r = Reader::new(&c, "test");
        assert_eq!(r.command_length().unwrap(), 306);
    }

    #[test]
    fn leader_subscription_request() {
        // subscribe vehicle "v" to speed and leader(100.0) for the whole run.
        let content = subscribe_content(
            "v",
            &[
                (id::VAR_SPEED, None),
                (id::VAR_LEADER, Some(Value::Double(100.0))),
            ],
        );
        let want: Vec<u8> = vec![
            0xc1, 0xd0, 0, 0, 0, 0, 0, 0, // begin -2^30
            0xc1, 0xd0, 0, 0, 0, 0, 0, 0, // end -2^30
            0, 0, 0, 1, b'v', // object
            2,    // variable count
            0x40, // speed
            0x68, 0x0b, 0x40, 0x59, 0, 0, 0, 0, 0, 0, // leader, double 100.0
        ];
        assert_eq!(content, want);
    }

    #[test]
    fn status_ok_and_refused() {
        // len 7 = 1 + id + result + i32 0 (empty description)
        let ok = [7, 0xc4, 0x00, 0, 0, 0, 0];
        Reader::new(&ok, "setSpeed").status(0xc4).unwrap();
        let err = [9, 0xc4, 0xff, 0, 0, 0, 2, b'n', b'o'];
        let e = Reader::new(&err, "setSpeed").status(0xc4).unwrap_err();
        assert!(
            matches!(&e, TraciError::Refused { command, status: "error", message } if command == "setSpeed" && message == "no"),
            "{e}"
        );
        let wrong = [7, 0xa4, 0x00, 0, 0, 0, 0];
        let e = Reader::new(&wrong, "setSpeed").status(0xc4).unwrap_err();
        assert!(e.to_string().contains("setSpeed"), "{e}");
    }

    #[test]
    fn get_response_with_a_leader_compound() {
        // response 0xb4, var 0x68, object "v", compound(2): string "w", double 1.5
        let mut b: Vec<u8> = vec![0, 0xb4, 0x68, 0, 0, 0, 1, b'v'];
        b.extend_from_slice(&[0x0f, 0, 0, 0, 2, 0x0c, 0, 0, 0, 1, b'w']);
        b.extend_from_slice(&[0x0b, 0x3f, 0xf8, 0, 0, 0, 0, 0, 0]);
        b[0] = b.len() as u8;
        let v = Reader::new(&b, "getLeader")
            .get_response(0xa4, 0x68, "v")
            .unwrap();
        assert_eq!(
            v,
            Value::Compound(vec![Value::Str("w".into()), Value::Double(1.5)])
        );
        // The same bytes as the answer to another variable: an error naming the command.
        let e = Reader::new(&b, "getSpeed")
            .get_response(0xa4, 0x40, "v")
            .unwrap_err();
        assert!(e.to_string().contains("getSpeed"), "{e}");
    }

    #[test]
    fn neighbours_are_an_untyped_list() {
        // 0xb4, 0xbf, "v", compound, i32 2: "a" 4.0 (0x4010...), "b" -1.0 (0xbff0...)
        let mut b: Vec<u8> = vec![0, 0xb4, 0xbf, 0, 0, 0, 1, b'v', 0x0f, 0, 0, 0, 2];
        b.extend_from_slice(&[0, 0, 0, 1, b'a', 0x40, 0x10, 0, 0, 0, 0, 0, 0]);
        b.extend_from_slice(&[0, 0, 0, 1, b'b', 0xbf, 0xf0, 0, 0, 0, 0, 0, 0]);
        b[0] = b.len() as u8;
        let n = Reader::new(&b, "getNeighbors")
            .get_response_with(0xa4, 0xbf, "v", Reader::neighbors)
            .unwrap();
        assert_eq!(n, vec![("a".to_string(), 4.0), ("b".to_string(), -1.0)]);
        // Read as a plain typed compound it is not one: an error, no panic.
        assert!(
            Reader::new(&b, "getNeighbors")
                .get_response(0xa4, 0xbf, "v")
                .is_err()
        );
    }

    #[test]
    fn subscription_result_with_an_error_variable() {
        // 0xe4, "v", 2 vars: speed ok 3.0 (0x4008...), lane index error "bad".
        let mut b: Vec<u8> = vec![0, 0xe4, 0, 0, 0, 1, b'v', 2];
        b.extend_from_slice(&[0x40, 0x00, 0x0b, 0x40, 0x08, 0, 0, 0, 0, 0, 0]);
        b.extend_from_slice(&[0x52, 0xff, 0x0c, 0, 0, 0, 3, b'b', b'a', b'd']);
        b[0] = b.len() as u8;
        let s = Reader::new(&b, "simulationStep").subscription().unwrap();
        assert_eq!(s.response, 0xe4);
        assert_eq!(s.object, "v");
        assert_eq!(s.get(0x40), Some(&Value::Double(3.0)));
        assert_eq!(s.get(0x52), None);
        assert_eq!(s.vars[1], (0x52, Err("bad".to_string())));
    }

    #[test]
    fn truncated_and_unknown_replies_are_errors_not_panics() {
        let e = Reader::new(&[5, 0xc4], "slowDown")
            .status(0xc4)
            .unwrap_err();
        assert!(e.to_string().contains("slowDown"), "{e}");
        let e = Reader::new(&[0x42], "getX").value().unwrap_err();
        assert!(e.to_string().contains("unknown value type 0x42"), "{e}");
        // A huge count over few bytes: an error, no allocation of the count.
        let e = Reader::new(&[0x0e, 0x7f, 0xff, 0xff, 0xff], "getIDList")
            .value()
            .unwrap_err();
        assert!(e.to_string().contains("ends early"), "{e}");
        let e = Reader::new(&[0, 0, 0, 0, 2], "x")
            .command_length()
            .unwrap_err();
        assert!(e.to_string().contains("shorter than its prefix"), "{e}");
    }

    #[test]
    fn values_round_trip() {
        let vals = [
            Value::UByte(200),
            Value::Byte(-3),
            Value::Int(-7),
            Value::Double(-0.25),
            Value::Str("ä".into()),
            Value::StrList(vec!["a".into(), String::new()]),
            Value::DoubleList(vec![1.0, 2.0]),
            Value::Pos2D(1.0, -2.0),
            Value::Pos3D(1.0, 2.0, 3.0),
            Value::Color([1, 2, 3, 4]),
            Value::Polygon(vec![(0.0, 1.0)]),
            Value::Compound(vec![Value::Int(1), Value::Str("x".into())]),
        ];
        for v in vals {
            let mut b = Vec::new();
            v.write(&mut b);
            let mut r = Reader::new(&b, "rt");
            assert_eq!(r.value().unwrap(), v);
            assert_eq!(r.remaining(), 0);
        }
        // Hand bytes: a string "ä" is 2 UTF-8 bytes.
        let mut b = Vec::new();
        Value::Str("ä".into()).write(&mut b);
        assert_eq!(b, [0x0c, 0, 0, 0, 2, 0xc3, 0xa4]);
    }
}
