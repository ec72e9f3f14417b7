"""An independent reader of an armctl recording (the `mcap` Python package): counts the messages
of each topic and validates every JSON message against its channel's JSON Schema. Prints one JSON
object: {"topics": {topic: count}, "validated": n, "errors": [...]}; exits 1 on any error."""

import json
import sys

import jsonschema
from mcap.reader import make_reader


def main(path: str) -> int:
    topics: dict[str, int] = {}
    validators: dict[int, jsonschema.protocols.Validator] = {}
    errors: list[str] = []
    validated = 0
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            if channel.message_encoding != "json":
                continue
            if schema is None or schema.encoding != "jsonschema":
                errors.append(f"{channel.topic}: JSON channel without a JSON Schema")
                continue
            v = validators.get(channel.id)
            if v is None:
                s = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(s)
                v = validators[channel.id] = jsonschema.Draft202012Validator(s)
            doc = json.loads(message.data)
            for e in v.iter_errors(doc):
                if len(errors) < 20:
                    errors.append(f"{channel.topic} seq {message.sequence}: {e.message}")
            validated += 1
    print(json.dumps({"topics": topics, "validated": validated, "errors": errors}))
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
