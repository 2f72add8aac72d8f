"""`antnav certs init DIR [--robot NAME] [--laptop NAME ...] [--address ADDR ...]`: a private CA and one
certificate per host, for the robot's TLS router with mutual authentication.

Made with the `cryptography` package (no `openssl` needed): ECDSA P-256 keys, certificates valid for
both server and client use (a robot's router listens; a laptop's router connects; robots' routers
may link to each other). The common name of each certificate is the host's name: the robot's
access-control policy names hosts by it (`access.operators`, `access.planners` in the profile).
Subject alternative names: the name, NAME.local, and every `--address` given (a DNS name or an IP
address), so that a laptop can check the robot's certificate against the address it dials.

Files written (private keys readable by their owner only):
  DIR/ca.pem                 the CA's certificate: copied to every host
  DIR/ca-key.pem             the CA's private key: stays here, offline (it signs new hosts)
  DIR/<host>.pem, DIR/<host>-key.pem   one certificate and key per host: copied to that host only
"""
from __future__ import annotations

import argparse
import datetime
import ipaddress
import os
import sys
from dataclasses import dataclass

from antnav.messages.keys import check_name

CA_NAME = "ca"
DAYS_CA = 3650
DAYS_HOST = 825


class CertError(ValueError):
    """A name, address or folder that cannot be used for the certificates."""


@dataclass(frozen=True)
class HostFiles:
    name: str
    cert: str
    key: str


def host_files(directory: str, name: str) -> HostFiles:
    """Where the certificate and key of host `name` live in `directory` (the profile's `tls.dir`)."""
    return HostFiles(name, os.path.join(directory, f"{name}.pem"), os.path.join(directory, f"{name}-key.pem"))


def ca_file(directory: str) -> str:
    return os.path.join(directory, f"{CA_NAME}.pem")


def _alt_names(name: str, addresses: tuple[str, ...]):
    from cryptography import x509

    names: list = [x509.DNSName(name), x509.DNSName(f"{name}.local")]
    for addr in addresses:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(addr)))
        except ValueError:
            names.append(x509.DNSName(addr))
    return names


def _write(path: str, data: bytes, private: bool) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if private else 0o644)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)


def _key():
    from cryptography.hazmat.primitives.asymmetric import ec

    return ec.generate_private_key(ec.SECP256R1())


def _key_pem(key) -> bytes:
    from cryptography.hazmat.primitives import serialization

    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def _load_ca(directory: str):
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization

    with open(ca_file(directory), "rb") as fh:
        cert = x509.load_pem_x509_certificate(fh.read())
    with open(os.path.join(directory, f"{CA_NAME}-key.pem"), "rb") as fh:
        key = serialization.load_pem_private_key(fh.read(), password=None)
    return cert, key


def make_ca(directory: str, common_name: str = "antnav-ca"):
    """A new self-signed CA in `directory` (ca.pem, ca-key.pem); returns (certificate, key)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import NameOID

    key = _key()
    now = datetime.datetime.now(datetime.timezone.utc)
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])
    cert = (x509.CertificateBuilder().subject_name(subject).issuer_name(subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=DAYS_CA))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                         content_commitment=False, key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
            .sign(key, hashes.SHA256()))
    from cryptography.hazmat.primitives import serialization

    _write(ca_file(directory), cert.public_bytes(serialization.Encoding.PEM), private=False)
    _write(os.path.join(directory, f"{CA_NAME}-key.pem"), _key_pem(key), private=True)
    return cert, key


def make_host(directory: str, name: str, addresses: tuple[str, ...] = (), ca=None) -> HostFiles:
    """A key and a certificate signed by the CA in `directory` for host `name` (its common name)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    check_host_name(name)
    ca_cert, ca_key = ca if ca is not None else _load_ca(directory)
    key = _key()
    now = datetime.datetime.now(datetime.timezone.utc)
    cert = (x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
            .issuer_name(ca_cert.subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=DAYS_HOST))
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=False, crl_sign=False,
                                         content_commitment=False, key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .add_extension(x509.SubjectAlternativeName(_alt_names(name, addresses)), critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
            .sign(ca_key, hashes.SHA256()))
    files = host_files(directory, name)
    _write(files.cert, cert.public_bytes(serialization.Encoding.PEM), private=False)
    _write(files.key, _key_pem(key), private=True)
    return files


def check_host_name(name: str) -> str:
    try:
        return check_name(name, "host name")
    except ValueError as exc:
        raise CertError(str(exc)) from None


def init(directory: str, robot: str, laptops: tuple[str, ...], addresses: tuple[str, ...] = (),
         force: bool = False) -> list[HostFiles]:
    """The CA (made once; reused when `directory` already has one) and a certificate for each host."""
    for name in (robot, *laptops):
        check_host_name(name)
    if len({robot, *laptops}) != 1 + len(laptops):
        raise CertError("every host needs its own name (the robot's and each laptop's)")
    os.makedirs(directory, exist_ok=True)
    ca = None
    if os.path.isfile(ca_file(directory)) and not force:
        try:
            ca = _load_ca(directory)
        except (OSError, ValueError) as exc:
            raise CertError(f"{directory}: an existing CA could not be read ({exc}); use --force for a new one") from None
    else:
        ca = make_ca(directory)
    hosts = [make_host(directory, robot, addresses, ca)]
    hosts += [make_host(directory, name, (), ca) for name in laptops]
    return hosts


def instructions(directory: str, robot: str, laptops: tuple[str, ...]) -> str:
    d = os.path.abspath(directory)
    r = host_files(d, robot)
    lines = [f"certificates in {d} (CA: {ca_file(d)})", "",
             f"to the robot ({robot}), into /etc/antnav/tls/ (or the profile's zenoh.tls.dir):",
             f"  {ca_file(d)}", f"  {r.cert}", f"  {r.key}   (private: owner-readable only)"]
    for name in laptops:
        h = host_files(d, name)
        lines += ["", f"to the laptop {name!r}, into the same folder there:", f"  {ca_file(d)}", f"  {h.cert}",
                  f"  {h.key}   (private)"]
    lines += ["", f"keep {os.path.join(d, 'ca-key.pem')} off the robot and the laptops (it signs new hosts:",
              f"  antnav certs init {directory} --robot {robot} --laptop NEW reuses it).",
              "the profile names the hosts: zenoh.tls.robot / zenoh.tls.laptop for the files each uses,",
              "access.operators and access.planners for who may send goal and cmd_vel."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav certs", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("init", help="make a private CA (once) and a certificate per host")
    p.add_argument("dir")
    p.add_argument("--robot", default="robot", help="the robot's host name (certificate common name)")
    p.add_argument("--laptop", action="append", default=[], help="a laptop's host name (repeatable; default laptop)")
    p.add_argument("--address", action="append", default=[],
                   help="an address laptops dial the robot at (IP or DNS name; repeatable)")
    p.add_argument("--force", action="store_true", help="make a new CA even if DIR has one")
    args = parser.parse_args(argv)
    laptops = tuple(args.laptop) or ("laptop",)
    try:
        init(args.dir, args.robot, laptops, tuple(args.address), args.force)
    except (CertError, OSError) as exc:
        print(f"antnav certs: {exc}", file=sys.stderr)
        return 2
    print(instructions(args.dir, args.robot, laptops))
    return 0


if __name__ == "__main__":
    sys.exit(main())
