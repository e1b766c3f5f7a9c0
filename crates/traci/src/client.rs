//! The TraCI client over one TCP connection: the commands pherl needs, each a method that
//! sends one request, reads its reply within the socket timeout and checks it.
//!
//! Errors: no reply within the timeout is [`TraciError::Timeout`], a closed connection
//! [`TraciError::Closed`] (with what the owner of the SUMO process knows of its end, see
//! [`Client::set_close_detail`]), a malformed reply [`TraciError::Protocol`], a command
//! SUMO rejects [`TraciError::Refused`]; each names the command. After a timeout, a
//! closed connection or a protocol error the stream's position is lost and every later
//! command fails with the first error's kind.

use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::time::Duration;

use crate::error::{Result, TraciError};
use crate::wire::{self, Reader, Subscription, Value, id};

/// The oldest TraCI API version whose encoding of pherl's commands this client follows
/// (API 20, SUMO 1.5: times in seconds as doubles, `changeLane`'s 2-item compound,
/// `VAR_LEADER` with its distance parameter). Only 22 (SUMO 1.28) is tested.
pub const MIN_API_VERSION: i32 = 20;

/// The largest reply pherl accepts (a step's subscription results for thousands of
/// vehicles are a few MB).
const MAX_MESSAGE: usize = 256 << 20;

/// The vehicle variables [`Client::subscribe_vehicle_state`] asks for.
pub const VEHICLE_STATE_VARS: [u8; 7] = [
    id::VAR_POSITION,
    id::VAR_LANE_ID,
    id::VAR_LANE_INDEX,
    id::VAR_LANEPOSITION,
    id::VAR_SPEED,
    id::VAR_LEADER,
    id::VAR_ROAD_ID,
];

/// One vehicle's state as subscribed by [`Client::subscribe_vehicle_state`].
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleState {
    /// Front position (x, y) in the network (m).
    pub position: (f64, f64),
    /// Lane id (`edge_index`, or `:junction_…` inside a junction).
    pub lane_id: String,
    /// Lane index (0 = rightmost).
    pub lane_index: i32,
    /// Position of the front on the lane (m from its start).
    pub lane_position: f64,
    /// Speed (m/s).
    pub speed: f64,
    /// The leader's id and the gap to it (front + minGap to its back, m), if any within
    /// the look-ahead.
    pub leader: Option<(String, f64)>,
    /// Edge id (`:junction…` inside a junction).
    pub road_id: String,
}

impl VehicleState {
    /// The state from a subscription result holding [`VEHICLE_STATE_VARS`].
    pub fn from_subscription(s: &Subscription) -> Result<VehicleState> {
        let bad = |what: &str| TraciError::Protocol {
            command: "simulationStep".into(),
            detail: format!("vehicle `{}`: {what}", s.object),
        };
        let get = |var: u8| -> Result<&Value> {
            match s.vars.iter().find(|(v, _)| *v == var) {
                Some((_, Ok(v))) => Ok(v),
                Some((_, Err(m))) => Err(bad(&format!("variable 0x{var:02x}: {m}"))),
                None => Err(bad(&format!("variable 0x{var:02x} missing"))),
            }
        };
        let double = |var: u8| -> Result<f64> {
            match get(var)? {
                Value::Double(x) => Ok(*x),
                v => Err(bad(&format!("variable 0x{var:02x} is a {}", v.type_name()))),
            }
        };
        let string = |var: u8| -> Result<String> {
            match get(var)? {
                Value::Str(x) => Ok(x.clone()),
                v => Err(bad(&format!("variable 0x{var:02x} is a {}", v.type_name()))),
            }
        };
        let position = match get(id::VAR_POSITION)? {
            Value::Pos2D(x, y) => (*x, *y),
            v => return Err(bad(&format!("position is a {}", v.type_name()))),
        };
        let lane_index = match get(id::VAR_LANE_INDEX)? {
            Value::Int(i) => *i,
            v => return Err(bad(&format!("lane index is a {}", v.type_name()))),
        };
        Ok(VehicleState {
            position,
            lane_id: string(id::VAR_LANE_ID)?,
            lane_index,
            lane_position: double(id::VAR_LANEPOSITION)?,
            speed: double(id::VAR_SPEED)?,
            leader: leader(get(id::VAR_LEADER)?).ok_or_else(|| bad("leader is not (id, gap)"))?,
            road_id: string(id::VAR_ROAD_ID)?,
        })
    }
}

/// A `VAR_LEADER` value: `Some(Some((id, gap)))`, `Some(None)` for no leader (SUMO sends
/// `("", -1)`), `None` when it is not that compound.
fn leader(v: &Value) -> Option<Option<(String, f64)>> {
    match v {
        Value::Compound(items) => match items.as_slice() {
            [Value::Str(id), Value::Double(gap)] => Some(if id.is_empty() {
                None
            } else {
                Some((id.clone(), *gap))
            }),
            _ => None,
        },
        _ => None,
    }
}

/// What went wrong on the stream, kept so that later commands fail the same way.
#[derive(Clone, Debug)]
enum Broken {
    Timeout,
    Closed,
    Other(String),
}

/// A connection to SUMO's TraCI server.
pub struct Client {
    stream: TcpStream,
    timeout: Duration,
    broken: Option<Broken>,
    close_detail: Option<Box<dyn FnMut() -> String + Send>>,
    buf: Vec<u8>,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client")
            .field("peer", &self.stream.peer_addr().ok())
            .field("timeout", &self.timeout)
            .finish_non_exhaustive()
    }
}

impl Client {
    /// A client over a connected `stream`; every read and write times out after `timeout`
    /// (a zero timeout is taken as 1 ms: the socket API refuses zero).
    pub fn new(stream: TcpStream, timeout: Duration) -> Result<Client> {
        let timeout = timeout.max(Duration::from_millis(1));
        let io = |source| TraciError::Io {
            command: "connect".into(),
            source,
        };
        stream.set_read_timeout(Some(timeout)).map_err(io)?;
        stream.set_write_timeout(Some(timeout)).map_err(io)?;
        stream.set_nodelay(true).map_err(io)?;
        Ok(Client {
            stream,
            timeout,
            broken: None,
            close_detail: None,
            buf: Vec::new(),
        })
    }

    /// Sets what a [`TraciError::Closed`] adds to its message (the SUMO process's exit
    /// status and last output): called once, when the connection is found closed.
    pub fn set_close_detail(&mut self, f: Box<dyn FnMut() -> String + Send>) {
        self.close_detail = Some(f);
    }

    /// Changes the timeout of every later read and write.
    pub fn set_timeout(&mut self, timeout: Duration) -> Result<()> {
        let timeout = timeout.max(Duration::from_millis(1));
        let io = |source| TraciError::Io {
            command: "set_timeout".into(),
            source,
        };
        self.stream.set_read_timeout(Some(timeout)).map_err(io)?;
        self.stream.set_write_timeout(Some(timeout)).map_err(io)?;
        self.timeout = timeout;
        Ok(())
    }

    /// The socket timeout.
    pub fn timeout(&self) -> Duration {
        self.timeout
    }

    fn closed(&mut self, command: &str) -> TraciError {
        let detail = match &mut self.close_detail {
            Some(f) => f(),
            None => String::new(),
        };
        TraciError::Closed {
            command: command.to_string(),
            detail,
        }
    }

    fn io_error(&mut self, command: &str, e: std::io::Error) -> TraciError {
        match e.kind() {
            ErrorKind::WouldBlock | ErrorKind::TimedOut => {
                self.broken = Some(Broken::Timeout);
                TraciError::Timeout {
                    command: command.to_string(),
                    timeout: self.timeout,
                }
            }
            ErrorKind::UnexpectedEof
            | ErrorKind::ConnectionReset
            | ErrorKind::ConnectionAborted
            | ErrorKind::BrokenPipe
            | ErrorKind::NotConnected => {
                self.broken = Some(Broken::Closed);
                self.closed(command)
            }
            _ => {
                self.broken = Some(Broken::Other(e.to_string()));
                TraciError::Io {
                    command: command.to_string(),
                    source: e,
                }
            }
        }
    }

    /// Sends one message of `commands` (framed) and returns the reply's body.
    fn exchange(&mut self, command: &str, commands: &[u8]) -> Result<Vec<u8>> {
        if let Some(b) = &self.broken {
            return Err(match b.clone() {
                Broken::Timeout => TraciError::Timeout {
                    command: command.to_string(),
                    timeout: self.timeout,
                },
                Broken::Closed => self.closed(command),
                Broken::Other(m) => TraciError::Io {
                    command: command.to_string(),
                    source: std::io::Error::other(format!("the connection failed earlier: {m}")),
                },
            });
        }
        let msg = wire::message(commands);
        if let Err(e) = self.stream.write_all(&msg) {
            return Err(self.io_error(command, e));
        }
        let mut len = [0u8; 4];
        if let Err(e) = self.stream.read_exact(&mut len) {
            return Err(self.io_error(command, e));
        }
        let total = i32::from_be_bytes(len);
        let body = usize::try_from(total)
            .ok()
            .and_then(|t| t.checked_sub(4))
            .filter(|&b| b <= MAX_MESSAGE);
        let Some(body) = body else {
            self.broken = Some(Broken::Other(format!("reply length {total}")));
            return Err(TraciError::Protocol {
                command: command.to_string(),
                detail: format!("reply length {total} (at most {MAX_MESSAGE} accepted)"),
            });
        };
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        buf.resize(body, 0);
        if let Err(e) = self.stream.read_exact(&mut buf) {
            return Err(self.io_error(command, e));
        }
        Ok(buf)
    }

    /// One command `cmd` with `content`; returns the reply after its (checked) status.
    fn call(&mut self, name: &str, cmd: u8, content: &[u8]) -> Result<(Vec<u8>, usize)> {
        let mut c = Vec::with_capacity(content.len() + 6);
        wire::put_command(&mut c, cmd, content);
        let reply = self.exchange(name, &c)?;
        let mut r = Reader::new(&reply, name);
        r.status(cmd)?;
        let pos = reply.len() - r.remaining();
        Ok((reply, pos))
    }

    /// Keeps `buf`'s allocation for the next reply.
    fn recycle(&mut self, buf: Vec<u8>) {
        self.buf = buf;
    }

    /// A get whose value `read` reads (see [`Reader::get_response_with`]).
    pub fn get_with<T>(
        &mut self,
        name: &str,
        cmd: u8,
        var: u8,
        object: &str,
        params: &[Value],
        read: impl FnOnce(&mut Reader<'_>) -> Result<T>,
    ) -> Result<T> {
        let (reply, pos) = self.call(name, cmd, &wire::var_content(var, object, params))?;
        let mut r = Reader::new(&reply[pos..], name);
        let v = r.get_response_with(cmd, var, object, read);
        let left = r.remaining();
        self.recycle(reply);
        let v = v?;
        if left != 0 {
            return Err(TraciError::Protocol {
                command: name.into(),
                detail: format!("{left} bytes after the response"),
            });
        }
        Ok(v)
    }

    /// A get: variable `var` of `object` in domain `cmd` (`CMD_GET_*`), with parameters.
    pub fn get(
        &mut self,
        name: &str,
        cmd: u8,
        var: u8,
        object: &str,
        params: &[Value],
    ) -> Result<Value> {
        self.get_with(name, cmd, var, object, params, |r| r.value())
    }

    /// A set: variable `var` of `object` in domain `cmd` (`CMD_SET_*`) to `value`.
    pub fn set(&mut self, name: &str, cmd: u8, var: u8, object: &str, value: Value) -> Result<()> {
        let (reply, _) = self.call(name, cmd, &wire::var_content(var, object, &[value]))?;
        self.recycle(reply);
        Ok(())
    }

    /// `getVersion`: (API version, SUMO's version string).
    pub fn get_version(&mut self) -> Result<(i32, String)> {
        let name = "getVersion";
        let (reply, pos) = self.call(name, id::CMD_GETVERSION, &[])?;
        let mut r = Reader::new(&reply[pos..], name);
        let out = (|| {
            r.command_length()?;
            let resp = r.u8()?;
            if resp != id::CMD_GETVERSION {
                return Err(r.error(format!("answer 0x{resp:02x}")));
            }
            Ok((r.i32()?, r.string()?))
        })();
        self.recycle(reply);
        out
    }

    /// [`Client::get_version`], then an error if SUMO's API is older than
    /// [`MIN_API_VERSION`]. Returns SUMO's version string.
    pub fn check_version(&mut self) -> Result<String> {
        let (api, sumo) = self.get_version()?;
        if api < MIN_API_VERSION {
            return Err(TraciError::VersionTooOld {
                sumo,
                api,
                need: MIN_API_VERSION,
            });
        }
        Ok(sumo)
    }

    /// `simulationStep`: one step (`target` 0) or up to time `target` (s); returns the
    /// subscription results of every subscribed object.
    pub fn simulation_step(&mut self, target: f64) -> Result<Vec<Subscription>> {
        let name = "simulationStep";
        let mut content = Vec::with_capacity(8);
        wire::put_f64(&mut content, target);
        let (reply, pos) = self.call(name, id::CMD_SIMSTEP, &content)?;
        let mut r = Reader::new(&reply[pos..], name);
        let out = (|| {
            let n = r.i32()?;
            let n = usize::try_from(n).map_err(|_| r.error(format!("{n} subscriptions")))?;
            let mut subs = Vec::with_capacity(n.min(r.remaining()));
            for _ in 0..n {
                subs.push(r.subscription()?);
            }
            Ok(subs)
        })();
        self.recycle(reply);
        out
    }

    /// A variable subscription (`CMD_SUBSCRIBE_*` `cmd`) of `object` to `vars` for the
    /// rest of the run; returns the first result (SUMO answers a subscription at once).
    pub fn subscribe(
        &mut self,
        name: &str,
        cmd: u8,
        object: &str,
        vars: &[(u8, Option<Value>)],
    ) -> Result<Option<Subscription>> {
        let (reply, pos) = self.call(name, cmd, &wire::subscribe_content(object, vars))?;
        if vars.is_empty() {
            self.recycle(reply);
            return Ok(None);
        }
        let mut r = Reader::new(&reply[pos..], name);
        let s = r.subscription();
        self.recycle(reply);
        let s = s?;
        if s.response != cmd.wrapping_add(id::RESPONSE_OFFSET) || s.object != object {
            return Err(TraciError::Protocol {
                command: name.into(),
                detail: format!(
                    "answer 0x{:02x}/`{}` for 0x{cmd:02x}/`{object}`",
                    s.response, s.object
                ),
            });
        }
        Ok(Some(s))
    }

    /// Subscribes vehicle `veh` to [`VEHICLE_STATE_VARS`] (the leader looked for within
    /// `leader_distance` m; 0 = SUMO's brake gap); each step's results then parse with
    /// [`VehicleState::from_subscription`].
    pub fn subscribe_vehicle_state(
        &mut self,
        veh: &str,
        leader_distance: f64,
    ) -> Result<VehicleState> {
        let vars: Vec<(u8, Option<Value>)> = VEHICLE_STATE_VARS
            .iter()
            .map(|&v| {
                let p = (v == id::VAR_LEADER).then_some(Value::Double(leader_distance));
                (v, p)
            })
            .collect();
        let s = self.subscribe(
            "vehicle.subscribe",
            id::CMD_SUBSCRIBE_VEHICLE_VARIABLE,
            veh,
            &vars,
        )?;
        match s {
            Some(s) => VehicleState::from_subscription(&s),
            None => Err(TraciError::Protocol {
                command: "vehicle.subscribe".into(),
                detail: "no result".into(),
            }),
        }
    }

    /// Subscribes the simulation to the departed and arrived vehicles of each step.
    pub fn subscribe_departed_arrived(&mut self) -> Result<()> {
        self.subscribe(
            "simulation.subscribe",
            id::CMD_SUBSCRIBE_SIM_VARIABLE,
            "",
            &[
                (id::VAR_DEPARTED_VEHICLES_IDS, None),
                (id::VAR_ARRIVED_VEHICLES_IDS, None),
            ],
        )?;
        Ok(())
    }

    /// A `get` whose reply must be the variant `pick` takes (`what` names it in the error).
    fn typed<T>(
        &mut self,
        (name, cmd, var, object): (&str, u8, u8, &str),
        what: &str,
        pick: fn(Value) -> Result<T, Value>,
    ) -> Result<T> {
        pick(self.get(name, cmd, var, object, &[])?).map_err(|v| TraciError::Protocol {
            command: name.into(),
            detail: format!("a {} instead of {what}", v.type_name()),
        })
    }

    fn string_list(&mut self, name: &str, cmd: u8, var: u8, object: &str) -> Result<Vec<String>> {
        self.typed((name, cmd, var, object), "a string list", |v| match v {
            Value::StrList(l) => Ok(l),
            v => Err(v),
        })
    }

    fn int(&mut self, name: &str, cmd: u8, var: u8, object: &str) -> Result<i32> {
        self.typed((name, cmd, var, object), "an int", |v| match v {
            Value::Int(i) => Ok(i),
            v => Err(v),
        })
    }

    fn double(&mut self, name: &str, cmd: u8, var: u8, object: &str) -> Result<f64> {
        self.typed((name, cmd, var, object), "a double", |v| match v {
            Value::Double(x) => Ok(x),
            v => Err(v),
        })
    }

    /// `simulation.getTime` (s).
    pub fn time(&mut self) -> Result<f64> {
        self.double(
            "simulation.getTime",
            id::CMD_GET_SIM_VARIABLE,
            id::VAR_TIME,
            "",
        )
    }

    /// `simulation.getDepartedIDList`: vehicles inserted in the last step.
    pub fn departed(&mut self) -> Result<Vec<String>> {
        self.string_list(
            "simulation.getDepartedIDList",
            id::CMD_GET_SIM_VARIABLE,
            id::VAR_DEPARTED_VEHICLES_IDS,
            "",
        )
    }

    /// `simulation.getArrivedIDList`: vehicles that arrived in the last step.
    pub fn arrived(&mut self) -> Result<Vec<String>> {
        self.string_list(
            "simulation.getArrivedIDList",
            id::CMD_GET_SIM_VARIABLE,
            id::VAR_ARRIVED_VEHICLES_IDS,
            "",
        )
    }

    /// `simulation.getPendingVehicles`: vehicles due but not yet inserted (no room).
    pub fn pending(&mut self) -> Result<Vec<String>> {
        self.string_list(
            "simulation.getPendingVehicles",
            id::CMD_GET_SIM_VARIABLE,
            id::VAR_PENDING_VEHICLES,
            "",
        )
    }

    /// `simulation.getMinExpectedNumber`: vehicles running or still to be inserted.
    pub fn min_expected(&mut self) -> Result<i32> {
        self.int(
            "simulation.getMinExpectedNumber",
            id::CMD_GET_SIM_VARIABLE,
            id::VAR_MIN_EXPECTED_VEHICLES,
            "",
        )
    }

    /// `vehicle.getIDList`: the vehicles in the network.
    pub fn vehicle_ids(&mut self) -> Result<Vec<String>> {
        self.string_list(
            "vehicle.getIDList",
            id::CMD_GET_VEHICLE_VARIABLE,
            id::ID_LIST,
            "",
        )
    }

    /// `vehicle.getLaneIndex`.
    pub fn lane_index(&mut self, veh: &str) -> Result<i32> {
        self.int(
            "vehicle.getLaneIndex",
            id::CMD_GET_VEHICLE_VARIABLE,
            id::VAR_LANE_INDEX,
            veh,
        )
    }

    /// `vehicle.getSpeed` (m/s).
    pub fn speed(&mut self, veh: &str) -> Result<f64> {
        self.double(
            "vehicle.getSpeed",
            id::CMD_GET_VEHICLE_VARIABLE,
            id::VAR_SPEED,
            veh,
        )
    }

    /// `vehicle.getNeighbors`: the neighbours relevant to a lane change, with their
    /// longitudinal gaps (m; negative when overlapping). `mode` is SUMO's bit set: bit 0
    /// right (1) or left (0), bit 1 leaders (1) or followers (0), bit 2 only those that
    /// block a change. At most one per side without the sublane model.
    pub fn neighbors(&mut self, veh: &str, mode: u8) -> Result<Vec<(String, f64)>> {
        self.get_with(
            "vehicle.getNeighbors",
            id::CMD_GET_VEHICLE_VARIABLE,
            id::VAR_NEIGHBORS,
            veh,
            &[Value::UByte(mode)],
            |r| r.neighbors(),
        )
    }

    /// `vehicle.changeLane`: to lane `lane` of its edge, holding it for `duration` s.
    pub fn change_lane(&mut self, veh: &str, lane: u8, duration: f64) -> Result<()> {
        let lane = i8::try_from(lane).map_err(|_| TraciError::Refused {
            command: "vehicle.changeLane".into(),
            status: "error",
            message: format!("lane index {lane} is above 127"),
        })?;
        self.set(
            "vehicle.changeLane",
            id::CMD_SET_VEHICLE_VARIABLE,
            id::CMD_CHANGELANE,
            veh,
            Value::Compound(vec![Value::Byte(lane), Value::Double(duration)]),
        )
    }

    /// `vehicle.slowDown`: to `speed` (m/s) linearly over `duration` s.
    pub fn slow_down(&mut self, veh: &str, speed: f64, duration: f64) -> Result<()> {
        self.set(
            "vehicle.slowDown",
            id::CMD_SET_VEHICLE_VARIABLE,
            id::CMD_SLOWDOWN,
            veh,
            Value::Compound(vec![Value::Double(speed), Value::Double(duration)]),
        )
    }

    /// `vehicle.setSpeed` (m/s; -1 gives control back to SUMO).
    pub fn set_speed(&mut self, veh: &str, speed: f64) -> Result<()> {
        self.set(
            "vehicle.setSpeed",
            id::CMD_SET_VEHICLE_VARIABLE,
            id::VAR_SPEED,
            veh,
            Value::Double(speed),
        )
    }

    /// `vehicle.setSpeedMode` (SUMO's bit set; 31 = all checks, the default).
    pub fn set_speed_mode(&mut self, veh: &str, mode: i32) -> Result<()> {
        self.set(
            "vehicle.setSpeedMode",
            id::CMD_SET_VEHICLE_VARIABLE,
            id::VAR_SPEEDSETMODE,
            veh,
            Value::Int(mode),
        )
    }

    /// `vehicle.setLaneChangeMode` (SUMO's bit set; 1621 is the default, 0 = only
    /// commanded changes, 512 = commanded changes that respect safety).
    pub fn set_lane_change_mode(&mut self, veh: &str, mode: i32) -> Result<()> {
        self.set(
            "vehicle.setLaneChangeMode",
            id::CMD_SET_VEHICLE_VARIABLE,
            id::VAR_LANECHANGE_MODE,
            veh,
            Value::Int(mode),
        )
    }

    /// `trafficlight.getIDList`.
    pub fn traffic_light_ids(&mut self) -> Result<Vec<String>> {
        self.string_list(
            "trafficlight.getIDList",
            id::CMD_GET_TL_VARIABLE,
            id::ID_LIST,
            "",
        )
    }

    /// `trafficlight.getRedYellowGreenState`: one letter per link.
    pub fn tl_state(&mut self, tls: &str) -> Result<String> {
        let name = "trafficlight.getRedYellowGreenState";
        match self.get(
            name,
            id::CMD_GET_TL_VARIABLE,
            id::TL_RED_YELLOW_GREEN_STATE,
            tls,
            &[],
        )? {
            Value::Str(s) => Ok(s),
            v => Err(TraciError::Protocol {
                command: name.into(),
                detail: format!("a {} instead of a string", v.type_name()),
            }),
        }
    }

    /// `trafficlight.setRedYellowGreenState`.
    pub fn set_tl_state(&mut self, tls: &str, state: &str) -> Result<()> {
        self.set(
            "trafficlight.setRedYellowGreenState",
            id::CMD_SET_TL_VARIABLE,
            id::TL_RED_YELLOW_GREEN_STATE,
            tls,
            Value::Str(state.to_string()),
        )
    }

    /// `trafficlight.getPhase`: the current phase's index.
    pub fn tl_phase(&mut self, tls: &str) -> Result<i32> {
        self.int(
            "trafficlight.getPhase",
            id::CMD_GET_TL_VARIABLE,
            id::TL_CURRENT_PHASE,
            tls,
        )
    }

    /// `trafficlight.setPhase`.
    pub fn set_tl_phase(&mut self, tls: &str, phase: i32) -> Result<()> {
        self.set(
            "trafficlight.setPhase",
            id::CMD_SET_TL_VARIABLE,
            id::TL_PHASE_INDEX,
            tls,
            Value::Int(phase),
        )
    }

    /// `close`: SUMO ends the simulation (writes its outputs) and exits.
    pub fn close(&mut self) -> Result<()> {
        let (reply, _) = self.call("close", id::CMD_CLOSE, &[])?;
        self.recycle(reply);
        self.broken = Some(Broken::Closed);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    //! The client against a fake server on loopback: bytes of SUMO's replies by hand.
    use super::*;
    use std::net::TcpListener;

    /// A server that reads one request and answers with `reply` (None: says nothing;
    /// `Some(empty)`: closes).
    fn fake(reply: Option<Vec<u8>>) -> (Client, std::thread::JoinHandle<Vec<u8>>) {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = l.local_addr().unwrap();
        let h = std::thread::spawn(move || {
            let (mut s, _) = l.accept().unwrap();
            let mut len = [0u8; 4];
            s.read_exact(&mut len).unwrap();
            let mut req = vec![0u8; i32::from_be_bytes(len) as usize - 4];
            s.read_exact(&mut req).unwrap();
            match reply {
                Some(r) if r.is_empty() => drop(s),
                Some(r) => {
                    s.write_all(&r).unwrap();
                    std::thread::sleep(Duration::from_millis(50));
                }
                None => std::thread::sleep(Duration::from_millis(600)),
            }
            req
        });
        let c = Client::new(
            TcpStream::connect(addr).unwrap(),
            Duration::from_millis(300),
        )
        .unwrap();
        (c, h)
    }

    fn version_reply(api: i32, ver: &str) -> Vec<u8> {
        // status: 7, 0x00, ok, "" ; response: len, 0x00, i32 api, string ver
        let mut body = vec![7, 0x00, 0x00, 0, 0, 0, 0];
        let mut resp = vec![0, 0x00];
        resp.extend_from_slice(&api.to_be_bytes());
        resp.extend_from_slice(&(ver.len() as i32).to_be_bytes());
        resp.extend_from_slice(ver.as_bytes());
        resp[0] = resp.len() as u8;
        body.extend(resp);
        let mut m = ((body.len() + 4) as i32).to_be_bytes().to_vec();
        m.extend(body);
        m
    }

    #[test]
    fn get_version_reads_api_and_version() {
        let (mut c, h) = fake(Some(version_reply(22, "SUMO v1_28_0")));
        assert_eq!(c.check_version().unwrap(), "SUMO v1_28_0");
        assert_eq!(h.join().unwrap(), [2, 0x00]);
    }

    #[test]
    fn an_old_api_version_is_a_clear_error() {
        let (mut c, h) = fake(Some(version_reply(17, "SUMO 0.32.0")));
        let e = c.check_version().unwrap_err();
        assert!(
            matches!(e, TraciError::VersionTooOld { api: 17, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("pip install eclipse-sumo"), "{e}");
        h.join().unwrap();
    }

    #[test]
    fn a_silent_server_times_out_and_stays_failed() {
        let (mut c, h) = fake(None);
        let t = std::time::Instant::now();
        let e = c.simulation_step(0.0).unwrap_err();
        assert!(t.elapsed() < Duration::from_secs(5));
        assert!(
            matches!(&e, TraciError::Timeout { command, .. } if command == "simulationStep"),
            "{e}"
        );
        let e = c.time().unwrap_err();
        assert!(
            matches!(&e, TraciError::Timeout { command, .. } if command == "simulation.getTime"),
            "{e}"
        );
        h.join().unwrap();
    }

    #[test]
    fn a_closed_connection_names_the_command_and_the_detail() {
        let (mut c, h) = fake(Some(Vec::new()));
        c.set_close_detail(Box::new(|| ": sumo exited with status 1".into()));
        let e = c.change_lane("v", 1, 1.0).unwrap_err();
        h.join().unwrap();
        assert!(matches!(e, TraciError::Closed { .. }), "{e}");
        assert_eq!(
            e.to_string(),
            "TraCI `vehicle.changeLane`: SUMO closed the connection: sumo exited with status 1"
        );
    }

    #[test]
    fn a_refused_set_carries_sumos_message() {
        let mut body = vec![0, 0xc4, 0xff, 0, 0, 0, 0];
        let msg = b"Vehicle 'x' is not known.";
        body[6] = msg.len() as u8;
        body.extend_from_slice(msg);
        body[0] = body.len() as u8;
        let mut m = ((body.len() + 4) as i32).to_be_bytes().to_vec();
        m.extend(body);
        let (mut c, h) = fake(Some(m));
        let e = c.set_speed("x", 3.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "TraCI `vehicle.setSpeed`: SUMO refused it (error): Vehicle 'x' is not known."
        );
        // setSpeed("x", 3.0): 0xc4, VAR_SPEED 0x40, "x", double 3.0
        assert_eq!(
            h.join().unwrap(),
            [
                17, 0xc4, 0x40, 0, 0, 0, 1, b'x', 0x0b, 0x40, 0x08, 0, 0, 0, 0, 0, 0
            ]
        );
    }

    #[test]
    fn a_step_parses_its_subscriptions() {
        // status ok for 0x02, then i32 1 subscription: 0xeb "" 1 var: departed ok ["a"].
        let mut body = vec![7, 0x02, 0x00, 0, 0, 0, 0, 0, 0, 0, 1];
        let mut sub = vec![
            0, 0xeb, 0, 0, 0, 0, 1, 0x74, 0x00, 0x0e, 0, 0, 0, 1, 0, 0, 0, 1, b'a',
        ];
        sub[0] = sub.len() as u8;
        body.extend(sub);
        let mut m = ((body.len() + 4) as i32).to_be_bytes().to_vec();
        m.extend(body);
        let (mut c, h) = fake(Some(m));
        let subs = c.simulation_step(0.0).unwrap();
        assert_eq!(subs.len(), 1);
        assert_eq!(subs[0].object, "");
        assert_eq!(
            subs[0].get(id::VAR_DEPARTED_VEHICLES_IDS),
            Some(&Value::StrList(vec!["a".into()]))
        );
        h.join().unwrap();
    }

    #[test]
    fn an_absurd_reply_length_is_a_protocol_error() {
        let (mut c, h) = fake(Some(vec![0xff, 0xff, 0xff, 0xff]));
        let e = c.get_version().unwrap_err();
        assert!(matches!(e, TraciError::Protocol { .. }), "{e}");
        assert!(e.to_string().contains("getVersion"), "{e}");
        h.join().unwrap();
    }
}
