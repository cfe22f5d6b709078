from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class FRISessionState(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    IDLE: _ClassVar[FRISessionState]
    MONITORING_WAIT: _ClassVar[FRISessionState]
    MONITORING_READY: _ClassVar[FRISessionState]
    COMMANDING_WAIT: _ClassVar[FRISessionState]
    COMMANDING_ACTIVE: _ClassVar[FRISessionState]

class FRIConnectionQuality(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    POOR: _ClassVar[FRIConnectionQuality]
    FAIR: _ClassVar[FRIConnectionQuality]
    GOOD: _ClassVar[FRIConnectionQuality]
    EXCELLENT: _ClassVar[FRIConnectionQuality]

class SafetyState(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    NORMAL_OPERATION: _ClassVar[SafetyState]
    SAFETY_STOP_LEVEL_0: _ClassVar[SafetyState]
    SAFETY_STOP_LEVEL_1: _ClassVar[SafetyState]
    SAFETY_STOP_LEVEL_2: _ClassVar[SafetyState]

class OperationMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    TEST_MODE_1: _ClassVar[OperationMode]
    TEST_MODE_2: _ClassVar[OperationMode]
    AUTOMATIC_MODE: _ClassVar[OperationMode]

class DriveState(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    OFF: _ClassVar[DriveState]
    TRANSITIONING: _ClassVar[DriveState]
    ACTIVE: _ClassVar[DriveState]

class ControlMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    POSITION_CONTROLMODE: _ClassVar[ControlMode]
    CARTESIAN_IMPEDANCE_CONTROLMODE: _ClassVar[ControlMode]
    JOINT_IMPEDANCE_CONTROLMODE: _ClassVar[ControlMode]
    NO_CONTROLMODE: _ClassVar[ControlMode]

class ClientCommandMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    NO_COMMAND_MODE: _ClassVar[ClientCommandMode]
    POSITION: _ClassVar[ClientCommandMode]
    WRENCH: _ClassVar[ClientCommandMode]
    TORQUE: _ClassVar[ClientCommandMode]
    CARTESIAN_POSE: _ClassVar[ClientCommandMode]

class OverlayType(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    NO_OVERLAY: _ClassVar[OverlayType]
    JOINT: _ClassVar[OverlayType]
    CARTESIAN: _ClassVar[OverlayType]

class FriIOType(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    BOOLEAN: _ClassVar[FriIOType]
    DIGITAL: _ClassVar[FriIOType]
    ANALOG: _ClassVar[FriIOType]

class FriIODirection(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    INPUT: _ClassVar[FriIODirection]
    OUTPUT: _ClassVar[FriIODirection]

class RedundancyStrategy(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    E1: _ClassVar[RedundancyStrategy]
    NONE: _ClassVar[RedundancyStrategy]
IDLE: FRISessionState
MONITORING_WAIT: FRISessionState
MONITORING_READY: FRISessionState
COMMANDING_WAIT: FRISessionState
COMMANDING_ACTIVE: FRISessionState
POOR: FRIConnectionQuality
FAIR: FRIConnectionQuality
GOOD: FRIConnectionQuality
EXCELLENT: FRIConnectionQuality
NORMAL_OPERATION: SafetyState
SAFETY_STOP_LEVEL_0: SafetyState
SAFETY_STOP_LEVEL_1: SafetyState
SAFETY_STOP_LEVEL_2: SafetyState
TEST_MODE_1: OperationMode
TEST_MODE_2: OperationMode
AUTOMATIC_MODE: OperationMode
OFF: DriveState
TRANSITIONING: DriveState
ACTIVE: DriveState
POSITION_CONTROLMODE: ControlMode
CARTESIAN_IMPEDANCE_CONTROLMODE: ControlMode
JOINT_IMPEDANCE_CONTROLMODE: ControlMode
NO_CONTROLMODE: ControlMode
NO_COMMAND_MODE: ClientCommandMode
POSITION: ClientCommandMode
WRENCH: ClientCommandMode
TORQUE: ClientCommandMode
CARTESIAN_POSE: ClientCommandMode
NO_OVERLAY: OverlayType
JOINT: OverlayType
CARTESIAN: OverlayType
BOOLEAN: FriIOType
DIGITAL: FriIOType
ANALOG: FriIOType
INPUT: FriIODirection
OUTPUT: FriIODirection
E1: RedundancyStrategy
NONE: RedundancyStrategy

class JointValues(_message.Message):
    __slots__ = ("value",)
    VALUE_FIELD_NUMBER: _ClassVar[int]
    value: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, value: _Optional[_Iterable[float]] = ...) -> None: ...

class TimeStamp(_message.Message):
    __slots__ = ("sec", "nanosec")
    SEC_FIELD_NUMBER: _ClassVar[int]
    NANOSEC_FIELD_NUMBER: _ClassVar[int]
    sec: int
    nanosec: int
    def __init__(self, sec: _Optional[int] = ..., nanosec: _Optional[int] = ...) -> None: ...

class CartesianVector(_message.Message):
    __slots__ = ("element",)
    ELEMENT_FIELD_NUMBER: _ClassVar[int]
    element: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, element: _Optional[_Iterable[float]] = ...) -> None: ...

class Checksum(_message.Message):
    __slots__ = ("crc32",)
    CRC32_FIELD_NUMBER: _ClassVar[int]
    crc32: int
    def __init__(self, crc32: _Optional[int] = ...) -> None: ...

class Transformation(_message.Message):
    __slots__ = ("name", "element", "timestamp")
    NAME_FIELD_NUMBER: _ClassVar[int]
    ELEMENT_FIELD_NUMBER: _ClassVar[int]
    TIMESTAMP_FIELD_NUMBER: _ClassVar[int]
    name: str
    element: _containers.RepeatedScalarFieldContainer[float]
    timestamp: TimeStamp
    def __init__(self, name: _Optional[str] = ..., element: _Optional[_Iterable[float]] = ..., timestamp: _Optional[_Union[TimeStamp, _Mapping]] = ...) -> None: ...

class FriIOValue(_message.Message):
    __slots__ = ("name", "type", "direction", "digitalValue", "analogValue")
    NAME_FIELD_NUMBER: _ClassVar[int]
    TYPE_FIELD_NUMBER: _ClassVar[int]
    DIRECTION_FIELD_NUMBER: _ClassVar[int]
    DIGITALVALUE_FIELD_NUMBER: _ClassVar[int]
    ANALOGVALUE_FIELD_NUMBER: _ClassVar[int]
    name: str
    type: FriIOType
    direction: FriIODirection
    digitalValue: int
    analogValue: float
    def __init__(self, name: _Optional[str] = ..., type: _Optional[_Union[FriIOType, str]] = ..., direction: _Optional[_Union[FriIODirection, str]] = ..., digitalValue: _Optional[int] = ..., analogValue: _Optional[float] = ...) -> None: ...

class RedundancyInformation(_message.Message):
    __slots__ = ("strategy", "value")
    STRATEGY_FIELD_NUMBER: _ClassVar[int]
    VALUE_FIELD_NUMBER: _ClassVar[int]
    strategy: RedundancyStrategy
    value: float
    def __init__(self, strategy: _Optional[_Union[RedundancyStrategy, str]] = ..., value: _Optional[float] = ...) -> None: ...

class MessageHeader(_message.Message):
    __slots__ = ("messageIdentifier", "sequenceCounter", "reflectedSequenceCounter")
    MESSAGEIDENTIFIER_FIELD_NUMBER: _ClassVar[int]
    SEQUENCECOUNTER_FIELD_NUMBER: _ClassVar[int]
    REFLECTEDSEQUENCECOUNTER_FIELD_NUMBER: _ClassVar[int]
    messageIdentifier: int
    sequenceCounter: int
    reflectedSequenceCounter: int
    def __init__(self, messageIdentifier: _Optional[int] = ..., sequenceCounter: _Optional[int] = ..., reflectedSequenceCounter: _Optional[int] = ...) -> None: ...

class ConnectionInfo(_message.Message):
    __slots__ = ("sessionState", "quality", "sendPeriod", "receiveMultiplier")
    SESSIONSTATE_FIELD_NUMBER: _ClassVar[int]
    QUALITY_FIELD_NUMBER: _ClassVar[int]
    SENDPERIOD_FIELD_NUMBER: _ClassVar[int]
    RECEIVEMULTIPLIER_FIELD_NUMBER: _ClassVar[int]
    sessionState: FRISessionState
    quality: FRIConnectionQuality
    sendPeriod: int
    receiveMultiplier: int
    def __init__(self, sessionState: _Optional[_Union[FRISessionState, str]] = ..., quality: _Optional[_Union[FRIConnectionQuality, str]] = ..., sendPeriod: _Optional[int] = ..., receiveMultiplier: _Optional[int] = ...) -> None: ...

class RobotInfo(_message.Message):
    __slots__ = ("numberOfJoints", "safetyState", "driveState", "operationMode", "controlMode")
    NUMBEROFJOINTS_FIELD_NUMBER: _ClassVar[int]
    SAFETYSTATE_FIELD_NUMBER: _ClassVar[int]
    DRIVESTATE_FIELD_NUMBER: _ClassVar[int]
    OPERATIONMODE_FIELD_NUMBER: _ClassVar[int]
    CONTROLMODE_FIELD_NUMBER: _ClassVar[int]
    numberOfJoints: int
    safetyState: SafetyState
    driveState: _containers.RepeatedScalarFieldContainer[DriveState]
    operationMode: OperationMode
    controlMode: ControlMode
    def __init__(self, numberOfJoints: _Optional[int] = ..., safetyState: _Optional[_Union[SafetyState, str]] = ..., driveState: _Optional[_Iterable[_Union[DriveState, str]]] = ..., operationMode: _Optional[_Union[OperationMode, str]] = ..., controlMode: _Optional[_Union[ControlMode, str]] = ...) -> None: ...

class MessageMonitorData(_message.Message):
    __slots__ = ("measuredJointPosition", "measuredTorque", "commandedJointPosition", "commandedTorque", "externalTorque", "externalForce", "readIORequest", "measuredCartesianPose", "measuredRedundancyInformation", "timestamp")
    MEASUREDJOINTPOSITION_FIELD_NUMBER: _ClassVar[int]
    MEASUREDTORQUE_FIELD_NUMBER: _ClassVar[int]
    COMMANDEDJOINTPOSITION_FIELD_NUMBER: _ClassVar[int]
    COMMANDEDTORQUE_FIELD_NUMBER: _ClassVar[int]
    EXTERNALTORQUE_FIELD_NUMBER: _ClassVar[int]
    EXTERNALFORCE_FIELD_NUMBER: _ClassVar[int]
    READIOREQUEST_FIELD_NUMBER: _ClassVar[int]
    MEASUREDCARTESIANPOSE_FIELD_NUMBER: _ClassVar[int]
    MEASUREDREDUNDANCYINFORMATION_FIELD_NUMBER: _ClassVar[int]
    TIMESTAMP_FIELD_NUMBER: _ClassVar[int]
    measuredJointPosition: JointValues
    measuredTorque: JointValues
    commandedJointPosition: JointValues
    commandedTorque: JointValues
    externalTorque: JointValues
    externalForce: CartesianVector
    readIORequest: _containers.RepeatedCompositeFieldContainer[FriIOValue]
    measuredCartesianPose: Transformation
    measuredRedundancyInformation: RedundancyInformation
    timestamp: TimeStamp
    def __init__(self, measuredJointPosition: _Optional[_Union[JointValues, _Mapping]] = ..., measuredTorque: _Optional[_Union[JointValues, _Mapping]] = ..., commandedJointPosition: _Optional[_Union[JointValues, _Mapping]] = ..., commandedTorque: _Optional[_Union[JointValues, _Mapping]] = ..., externalTorque: _Optional[_Union[JointValues, _Mapping]] = ..., externalForce: _Optional[_Union[CartesianVector, _Mapping]] = ..., readIORequest: _Optional[_Iterable[_Union[FriIOValue, _Mapping]]] = ..., measuredCartesianPose: _Optional[_Union[Transformation, _Mapping]] = ..., measuredRedundancyInformation: _Optional[_Union[RedundancyInformation, _Mapping]] = ..., timestamp: _Optional[_Union[TimeStamp, _Mapping]] = ...) -> None: ...

class MessageIpoData(_message.Message):
    __slots__ = ("jointPosition", "cartesianPose", "redundancyInformation", "clientCommandMode", "overlayType", "trackingPerformance")
    JOINTPOSITION_FIELD_NUMBER: _ClassVar[int]
    CARTESIANPOSE_FIELD_NUMBER: _ClassVar[int]
    REDUNDANCYINFORMATION_FIELD_NUMBER: _ClassVar[int]
    CLIENTCOMMANDMODE_FIELD_NUMBER: _ClassVar[int]
    OVERLAYTYPE_FIELD_NUMBER: _ClassVar[int]
    TRACKINGPERFORMANCE_FIELD_NUMBER: _ClassVar[int]
    jointPosition: JointValues
    cartesianPose: Transformation
    redundancyInformation: RedundancyInformation
    clientCommandMode: ClientCommandMode
    overlayType: OverlayType
    trackingPerformance: float
    def __init__(self, jointPosition: _Optional[_Union[JointValues, _Mapping]] = ..., cartesianPose: _Optional[_Union[Transformation, _Mapping]] = ..., redundancyInformation: _Optional[_Union[RedundancyInformation, _Mapping]] = ..., clientCommandMode: _Optional[_Union[ClientCommandMode, str]] = ..., overlayType: _Optional[_Union[OverlayType, str]] = ..., trackingPerformance: _Optional[float] = ...) -> None: ...

class MessageCommandData(_message.Message):
    __slots__ = ("jointPosition", "cartesianWrenchFeedForward", "jointTorque", "commandedTransformations", "writeIORequest", "cartesianPose", "redundancyInformation")
    JOINTPOSITION_FIELD_NUMBER: _ClassVar[int]
    CARTESIANWRENCHFEEDFORWARD_FIELD_NUMBER: _ClassVar[int]
    JOINTTORQUE_FIELD_NUMBER: _ClassVar[int]
    COMMANDEDTRANSFORMATIONS_FIELD_NUMBER: _ClassVar[int]
    WRITEIOREQUEST_FIELD_NUMBER: _ClassVar[int]
    CARTESIANPOSE_FIELD_NUMBER: _ClassVar[int]
    REDUNDANCYINFORMATION_FIELD_NUMBER: _ClassVar[int]
    jointPosition: JointValues
    cartesianWrenchFeedForward: CartesianVector
    jointTorque: JointValues
    commandedTransformations: _containers.RepeatedCompositeFieldContainer[Transformation]
    writeIORequest: _containers.RepeatedCompositeFieldContainer[FriIOValue]
    cartesianPose: Transformation
    redundancyInformation: RedundancyInformation
    def __init__(self, jointPosition: _Optional[_Union[JointValues, _Mapping]] = ..., cartesianWrenchFeedForward: _Optional[_Union[CartesianVector, _Mapping]] = ..., jointTorque: _Optional[_Union[JointValues, _Mapping]] = ..., commandedTransformations: _Optional[_Iterable[_Union[Transformation, _Mapping]]] = ..., writeIORequest: _Optional[_Iterable[_Union[FriIOValue, _Mapping]]] = ..., cartesianPose: _Optional[_Union[Transformation, _Mapping]] = ..., redundancyInformation: _Optional[_Union[RedundancyInformation, _Mapping]] = ...) -> None: ...

class MessageEndOf(_message.Message):
    __slots__ = ("messageLength", "messageChecksum")
    MESSAGELENGTH_FIELD_NUMBER: _ClassVar[int]
    MESSAGECHECKSUM_FIELD_NUMBER: _ClassVar[int]
    messageLength: int
    messageChecksum: Checksum
    def __init__(self, messageLength: _Optional[int] = ..., messageChecksum: _Optional[_Union[Checksum, _Mapping]] = ...) -> None: ...

class FRIMonitoringMessage(_message.Message):
    __slots__ = ("header", "robotInfo", "monitorData", "connectionInfo", "ipoData", "requestedTransformations", "endOfMessageData")
    HEADER_FIELD_NUMBER: _ClassVar[int]
    ROBOTINFO_FIELD_NUMBER: _ClassVar[int]
    MONITORDATA_FIELD_NUMBER: _ClassVar[int]
    CONNECTIONINFO_FIELD_NUMBER: _ClassVar[int]
    IPODATA_FIELD_NUMBER: _ClassVar[int]
    REQUESTEDTRANSFORMATIONS_FIELD_NUMBER: _ClassVar[int]
    ENDOFMESSAGEDATA_FIELD_NUMBER: _ClassVar[int]
    header: MessageHeader
    robotInfo: RobotInfo
    monitorData: MessageMonitorData
    connectionInfo: ConnectionInfo
    ipoData: MessageIpoData
    requestedTransformations: _containers.RepeatedCompositeFieldContainer[Transformation]
    endOfMessageData: MessageEndOf
    def __init__(self, header: _Optional[_Union[MessageHeader, _Mapping]] = ..., robotInfo: _Optional[_Union[RobotInfo, _Mapping]] = ..., monitorData: _Optional[_Union[MessageMonitorData, _Mapping]] = ..., connectionInfo: _Optional[_Union[ConnectionInfo, _Mapping]] = ..., ipoData: _Optional[_Union[MessageIpoData, _Mapping]] = ..., requestedTransformations: _Optional[_Iterable[_Union[Transformation, _Mapping]]] = ..., endOfMessageData: _Optional[_Union[MessageEndOf, _Mapping]] = ...) -> None: ...

class FRICommandMessage(_message.Message):
    __slots__ = ("header", "commandData", "endOfMessageData")
    HEADER_FIELD_NUMBER: _ClassVar[int]
    COMMANDDATA_FIELD_NUMBER: _ClassVar[int]
    ENDOFMESSAGEDATA_FIELD_NUMBER: _ClassVar[int]
    header: MessageHeader
    commandData: MessageCommandData
    endOfMessageData: MessageEndOf
    def __init__(self, header: _Optional[_Union[MessageHeader, _Mapping]] = ..., commandData: _Optional[_Union[MessageCommandData, _Mapping]] = ..., endOfMessageData: _Optional[_Union[MessageEndOf, _Mapping]] = ...) -> None: ...
